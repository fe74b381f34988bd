"""One vehicle's slot in the emulator's shared :class:`~fcdapf_mav.control.fleet.Fleet`.

The emulator steps all its vehicles in one compiled call per tick (``Fleet(N).step``); each
:class:`~fcdapf_mav.emulator.vehicle.EmulatedVehicle` sees only its own row, through a slot that
reads and commands like a one-vehicle fleet (index 0 is the vehicle itself). Stepping is the
emulator's (:meth:`step_all`), never a slot's. The kernel integrates each vehicle on its own, so
N vehicles in one fleet fly bit for bit as N one-vehicle fleets (tests/control).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.control.params import ControlParams


class FleetSlot:
    """Vehicle ``i`` of ``fleet``, addressed as vehicle 0 (the :class:`Fleet` API it uses).

    The read-only row views are taken once: a fleet allocates its arrays at construction and
    only writes into them, so each view always shows the vehicle's current values."""

    __slots__ = (
        "_f",
        "_i",
        "armed",
        "behaviour",
        "behaviour_done",
        "energy_j",
        "home_ned",
        "landed",
        "omega",
        "power_w",
        "state",
    )

    def __init__(self, fleet: Fleet, i: int) -> None:
        if not 0 <= i < fleet.n:
            raise IndexError(f"vehicle {i} of a fleet of {fleet.n}")
        self._f = fleet
        self._i = i
        rows = slice(i, i + 1)
        self.state: np.ndarray = fleet.state[rows]
        """(1, 12) state, layout ``fcdapf_mav.state``."""
        self.omega: np.ndarray = fleet.omega[rows]
        self.armed: np.ndarray = fleet.armed[rows]
        self.landed: np.ndarray = fleet.landed[rows]
        self.behaviour: np.ndarray = fleet.behaviour[rows]
        self.behaviour_done: np.ndarray = fleet.behaviour_done[rows]
        self.energy_j: np.ndarray = fleet.energy_j[rows]
        self.power_w: np.ndarray = fleet.power_w[rows]
        self.home_ned: np.ndarray = fleet.home_ned[rows]

    @property
    def index(self) -> int:
        """The vehicle's row in the shared fleet."""
        return self._i

    def _own(self, i: int) -> int:
        if i != 0:
            raise IndexError(f"a fleet slot holds vehicle 0 only, got {i}")
        return self._i

    # commands
    def arm(self, i: int) -> None:
        self._f.arm(self._own(i))

    def disarm(self, i: int) -> None:
        self._f.disarm(self._own(i))

    def set_behaviour(self, i: int, behaviour: Any, **kwargs: float) -> None:
        self._f.set_behaviour(self._own(i), behaviour, **kwargs)

    def set_setpoint(self, i: int, *args: Any, **kwargs: Any) -> None:
        self._f.set_setpoint(self._own(i), *args, **kwargs)

    def reset(self, i: int, pos_ned: Any, yaw_rad: float = 0.0) -> None:
        self._f.reset(self._own(i), pos_ned, yaw_rad)

    def set_home(self, i: int, pos_ned: Any) -> None:
        self._f.set_home(self._own(i), pos_ned)

    # parameters: this vehicle's own
    def param_names(self) -> list[str]:
        return self._f.param_names()

    def get_param(self, name: str) -> float:
        return self._f.get_param(name, vehicle=self._i)

    def set_param(self, name: str, value: float) -> None:
        self._f.set_param(name, value, vehicle=self._i)

    def vehicle_params(self, i: int = 0) -> ControlParams:
        return self._f.vehicle_params(self._own(i))


__all__ = ["FleetSlot"]

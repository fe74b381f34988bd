"""Contract between the flight controller / fleet simulation and its users (emulator, offline sim).

A setpoint is exactly what MAVLink's SET_POSITION_TARGET_LOCAL_NED can carry, so the emulator only
translates messages: it maps the type_mask to ``SP_*`` flags and the frame to local NED.

Per-vehicle *behaviours* are the controller-level building blocks of the autopilot's modes:
PX4 OFFBOARD and ArduPilot GUIDED run ``SETPOINT``; AUTO.TAKEOFF runs ``TAKEOFF``; AUTO.LOITER
(Hold) and a lost offboard stream run ``HOLD``; AUTO.LAND runs ``LAND``; AUTO.RTL runs ``RTL``.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Protocol

import numpy as np

# Setpoint content flags (bit set = field is used). Fleet-wide arrays of shape (N,) int64.
SP_POS = 1
"""Track ``pos_ned`` (m)."""
SP_VEL = 2
"""Track ``vel_ned`` (m/s); with SP_POS it is a velocity feed-forward."""
SP_ACC = 4
"""Acceleration feed-forward ``acc_ned`` (m/s^2)."""
SP_YAW = 8
"""Track ``yaw_rad``."""
SP_YAW_RATE = 16
"""Track ``yaw_rate_rad_s``."""

SP_CONTENT = SP_POS | SP_VEL | SP_ACC
"""The translational part of the flags."""
SETPOINT_CONTENT_COMBOS = frozenset(
    {SP_POS, SP_VEL, SP_ACC, SP_POS | SP_VEL, SP_POS | SP_VEL | SP_ACC}
)
"""Values of ``flags & SP_CONTENT`` that PX4 accepts from SET_POSITION_TARGET_LOCAL_NED (each may
add SP_YAW and/or SP_YAW_RATE; with both, yaw is tracked and the rate is a feed-forward)."""


class Behaviour(IntEnum):
    """What the controller of one vehicle is doing."""

    IDLE = 0
    """Disarmed or landed: rotors at zero, state frozen on the ground."""
    SETPOINT = 1
    """Track the external setpoint (offboard / guided)."""
    TAKEOFF = 2
    """Climb vertically to the takeoff altitude at MPC_TKO_SPEED, then hold there."""
    HOLD = 3
    """Hold the position (and yaw) captured when the behaviour started."""
    LAND = 4
    """Descend at MPC_LAND_SPEED at the current horizontal position until landed."""
    RTL = 5
    """Climb to RTL_RETURN_ALT, fly to home, descend and land."""


class FleetLike(Protocol):
    """What the emulator and the offline simulator need from N simulated vehicles."""

    n: int
    t_s: float
    dt_s: float

    @property
    def state(self) -> np.ndarray:
        """Fleet state (N, 12), layout in ``fcdapf_mav.state``; read-only view."""

    @property
    def omega(self) -> np.ndarray:
        """Rotor speeds (N, 4) rad/s of the last step."""

    @property
    def armed(self) -> np.ndarray:
        """(N,) bool."""

    @property
    def landed(self) -> np.ndarray:
        """(N,) bool, from the landed detector."""

    @property
    def behaviour(self) -> np.ndarray:
        """(N,) int64 of ``Behaviour`` values."""

    @property
    def energy_j(self) -> np.ndarray:
        """(N,) rotor energy used so far (J): the integral of ``power_w`` (mechanical shaft
        energy, ``dynamics.rotor_power_w``; divide by a drive efficiency for electrical)."""

    @property
    def power_w(self) -> np.ndarray:
        """(N,) instantaneous rotor power (W)."""

    def step(self, n_steps: int = 1) -> None:
        """Advance every vehicle by ``n_steps`` fixed steps of ``dt_s``."""

    def arm(self, i: int) -> None: ...
    def disarm(self, i: int) -> None: ...
    def set_behaviour(self, i: int, behaviour: Behaviour, **kwargs: float) -> None: ...

    def set_setpoint(
        self,
        i: int,
        flags: int,
        pos_ned: np.ndarray | None = None,
        vel_ned: np.ndarray | None = None,
        acc_ned: np.ndarray | None = None,
        yaw_rad: float = float("nan"),
        yaw_rate_rad_s: float = float("nan"),
    ) -> None: ...

    def get_param(self, name: str) -> float: ...
    def set_param(self, name: str, value: float) -> None: ...
    def param_names(self) -> list[str]: ...

"""The 12-state model and flight controller as a vehicle model of the offline simulator.

:class:`FleetModel` satisfies ``planner.sim.VehicleModel``: each simulator step hands every vehicle
its planner setpoint (position + velocity feed-forward + yaw, exactly what the ground station sends
as SET_POSITION_TARGET_LOCAL_NED in offboard mode) and advances a ``control.Fleet`` by the matching
number of 2 ms physics steps. The offline simulator then flies the same vehicles the emulator flies,
without MAVLink, so its first formed time is the reference for the end-to-end runs.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.control.api import SP_POS, SP_VEL, SP_YAW, Behaviour
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.control.params import ControlParams
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.state import POS, VEL


class FleetModel:
    """N full-model vehicles in offboard-like setpoint tracking (see module docstring)."""

    def __init__(
        self,
        n: int,
        airframe: Airframe | None = None,
        params: ControlParams | None = None,
        physics_dt_s: float = 0.002,
    ) -> None:
        self.n = n
        self.fleet = Fleet(n, airframe=airframe or Airframe(), params=params, dt_s=physics_dt_s)

    def reset(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray) -> None:
        """Place the vehicles hovering at ``pos_ned_m`` (N, 3), armed and holding there.

        The fleet starts at rest: ``vel_ned_m_s`` must be zero (the simulator starts every run
        from a hover), anything else is refused rather than silently dropped.
        """
        pos = np.asarray(pos_ned_m, dtype=np.float64).reshape(self.n, 3)
        vel = np.asarray(vel_ned_m_s, dtype=np.float64).reshape(self.n, 3)
        if np.any(vel != 0.0):
            raise ValueError("FleetModel.reset: vel_ned_m_s must be zero (starts from a hover)")
        for i in range(self.n):
            self.fleet.reset(i, pos[i])
            self.fleet.arm(i)
            self.fleet.set_behaviour(i, Behaviour.SETPOINT)
            self.fleet.set_setpoint(i, SP_POS, pos_ned=pos[i])

    def step(
        self,
        setpoint_ned_m: np.ndarray,
        vel_ff_ned_m_s: np.ndarray,
        yaw_rad: np.ndarray,
        dt_s: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Track the setpoints for ``dt_s`` (a multiple of the physics step); return the new
        positions and velocities ``(N, 3)``."""
        n_steps = round(dt_s / self.fleet.dt_s)
        if n_steps < 1 or abs(n_steps * self.fleet.dt_s - dt_s) > 1e-9:
            raise ValueError(
                f"FleetModel.step: dt_s = {dt_s!r}: expected a multiple of the physics step "
                f"{self.fleet.dt_s} s"
            )
        for i in range(self.n):
            yaw = float(yaw_rad[i])
            flags = SP_POS | SP_VEL | (SP_YAW if np.isfinite(yaw) else 0)
            self.fleet.set_setpoint(
                i, flags, pos_ned=setpoint_ned_m[i], vel_ned=vel_ff_ned_m_s[i], yaw_rad=yaw
            )
        self.fleet.step(n_steps)
        state = self.fleet.state
        return state[:, POS].copy(), state[:, VEL].copy()

    @property
    def energy_j(self) -> np.ndarray | None:
        """(N,) rotor shaft energy used since ``reset`` (J)."""
        return self.fleet.energy_j.copy()

"""Offline simulator: a scenario flown by a planner and a pluggable vehicle model, faster than real
time.

:func:`simulate` owns the clock. Every ``dt_s`` it steps the vehicle model; every
``planner_period_s`` (a multiple of ``dt_s``) it calls ``planner.tick`` with the vehicles'
positions, velocities and the moving obstacles' true positions (a perfect obstacle tracker). It
stops when the formation has been held for ``stop_hold_s`` and no obstacle moves any more, when
nothing has moved for ``stall_stop_s`` (off by default), or at ``t_max_s``.

The vehicle model is a seam (:class:`VehicleModel`): the default :class:`PointMassModel` is a
kinematic point mass with speed and acceleration limits. To fly the 12-state model and flight
controller instead, wrap a ``control.FleetLike`` in an object with the same three members: ``reset``
places the fleet at the start positions (hovering at altitude), ``step`` sends each vehicle the
setpoint as ``SP_POS | SP_VEL | SP_YAW`` (``set_setpoint``), advances the fleet by
``dt_s / fleet.dt_s`` steps and returns the state's position and velocity slices, and ``energy_j``
returns ``fleet.energy_j``. Nothing else in this module depends on the model.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from fcdapf_mav.formation_detector import FormationDetector, formed_mask
from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.fuzzy import FuzzySurface
from fcdapf_mav.planner.scenario import Scenario

logger = logging.getLogger(__name__)

STALL_SPEED_M_S = 0.05
"""Below this speed (m/s, per axis) every vehicle counts as still, for ``sim.stall_stop_s``."""


@runtime_checkable
class VehicleModel(Protocol):
    """N simulated vehicles driven by position + velocity feed-forward + yaw setpoints (local
    NED)."""

    def reset(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray) -> None:
        """Place the vehicles: positions and velocities ``(N, 3)`` (m, m/s)."""

    def step(
        self,
        setpoint_ned_m: np.ndarray,
        vel_ff_ned_m_s: np.ndarray,
        yaw_rad: np.ndarray,
        dt_s: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``dt_s`` (s) tracking the setpoints ``(N, 3)``, ``(N, 3)``, ``(N,)``; return
        the new positions ``(N, 3)`` (m) and velocities ``(N, 3)`` (m/s)."""

    @property
    def energy_j(self) -> np.ndarray | None:
        """``(N,)`` energy used so far (J), or ``None`` if the model has no power model."""


@dataclass(frozen=True)
class PointMassParams:
    """Limits of the kinematic point mass."""

    max_speed_m_s: float = 12.0
    """Speed limit (m/s)."""
    max_accel_m_s2: float = 3.0
    """Acceleration limit (m/s^2), on the norm of the 3-D acceleration."""
    kp_pos_1_s: float = 1.5
    """Position-error gain of the velocity command (1/s)."""


class PointMassModel:
    """Kinematic point masses: ``v_cmd = v_ff + kp (p_sp - p)`` clipped to the speed limit, the
    velocity slews toward ``v_cmd`` at most at the acceleration limit, then ``p += v dt``."""

    def __init__(self, n: int, params: PointMassParams | None = None) -> None:
        self.n = n
        self.params = params or PointMassParams()
        self.pos = np.zeros((n, 3))
        self.vel = np.zeros((n, 3))

    def reset(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray) -> None:
        """Place the vehicles (``(N, 3)`` each)."""
        self.pos = np.array(pos_ned_m, dtype=np.float64).reshape(self.n, 3)
        self.vel = np.array(vel_ned_m_s, dtype=np.float64).reshape(self.n, 3)

    def step(
        self,
        setpoint_ned_m: np.ndarray,
        vel_ff_ned_m_s: np.ndarray,
        yaw_rad: np.ndarray,
        dt_s: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One step; yaw is ignored by a point mass. Returns copies of position and velocity."""
        p = self.params
        kernels.point_mass_step(
            self.pos,
            self.vel,
            np.ascontiguousarray(setpoint_ned_m, dtype=np.float64),
            np.ascontiguousarray(vel_ff_ned_m_s, dtype=np.float64),
            p.kp_pos_1_s,
            p.max_speed_m_s,
            p.max_accel_m_s2,
            dt_s,
        )
        return self.pos.copy(), self.vel.copy()

    @property
    def energy_j(self) -> np.ndarray | None:
        """A point mass has no power model."""
        return None


@dataclass(frozen=True, eq=False)
class SimResult:
    """Trajectories of one simulated run (T samples every ``dt_s``, N vehicles, Mm moving
    obstacles)."""

    scenario: Scenario
    algorithm: str
    t_s: np.ndarray
    """(T,) time (s)."""
    pos_ned_m: np.ndarray
    """(T, N, 3) positions (m)."""
    vel_ned_m_s: np.ndarray
    """(T, N, 3) velocities (m/s)."""
    status: np.ndarray
    """(T, N) int8 planner status of the latest tick."""
    overridden: np.ndarray
    """(T, N) bool: the safety check replaced the setpoint at the latest tick."""
    moving_ne_m: np.ndarray
    """(T, Mm, 2) moving-obstacle positions (m)."""
    exit: str
    """``"formed"`` (formation held, nothing moving), ``"stalled"`` (nothing moved for
    ``sim.stall_stop_s``, unformed) or ``"timeout"``."""
    ticks: int
    """Number of planner ticks."""
    wall_time_s: float
    """Wall-clock duration of the run (s)."""
    escapes: np.ndarray | None
    """(N,) escapes started per vehicle (FCDAPF), else ``None``."""
    energy_j: np.ndarray | None
    """(N,) energy used (J) if the vehicle model provides it."""

    @property
    def goals_ne_m(self) -> np.ndarray:
        """(N, 2) goals (m)."""
        return self.scenario.goals_ne_m


def simulate(
    scenario: Scenario,
    algorithm: str | None = None,
    *,
    model: VehicleModel | None = None,
    surface: FuzzySurface | None = None,
    t_max_s: float | None = None,
) -> SimResult:
    """Fly ``scenario`` with ``algorithm`` (registry name; default the scenario's) and return the
    run.

    ``model`` defaults to :class:`PointMassModel` with the scenario's ``sim`` limits; ``surface`` is
    a compiled fuzzy surface to share between runs; ``t_max_s`` overrides ``sim.t_max_s``.
    """
    name = algorithm or scenario.algorithm
    planner = scenario.make_planner(name, surface=surface)
    world = scenario.world
    sim = scenario.sim
    metrics = scenario.metrics
    dt = sim.dt_s
    n_sub = round(scenario.params.planner_period_s / dt)
    if n_sub < 1 or abs(n_sub * dt - scenario.params.planner_period_s) > 1e-9:
        raise PlannerInputError("sim.dt_s", dt, "a divisor of the planner period")
    t_max = sim.t_max_s if t_max_s is None else t_max_s
    n_steps = math.ceil(t_max / dt)
    n = scenario.n
    if model is None:
        model = PointMassModel(
            n, PointMassParams(sim.max_speed_m_s, sim.max_accel_m_s2, sim.kp_pos_1_s)
        )
    alt = -world.altitude_m
    pos = np.hstack([scenario.starts_ne_m, np.full((n, 1), alt)])
    vel = np.zeros((n, 3))
    model.reset(pos, vel)

    m = len(world.moving)
    ts = np.empty(n_steps + 1)
    p_rec = np.empty((n_steps + 1, n, 3))
    v_rec = np.empty((n_steps + 1, n, 3))
    s_rec = np.empty((n_steps + 1, n), dtype=np.int8)
    o_rec = np.empty((n_steps + 1, n), dtype=bool)
    m_rec = np.empty((n_steps + 1, m, 2))
    moving_done_s = world.moving.finish_time_s
    goals = scenario.goals_ne_m
    detector = FormationDetector(metrics.criterion)
    hold = max(sim.stop_hold_s, metrics.dwell_s)
    still_since: float | None = None
    exit_reason = "timeout"
    wall0 = time.perf_counter()
    k = 0
    moving = world.moving.positions_at(0.0)
    out = planner.tick(0.0, pos[:, :2], vel[:, :2], moving)
    ticks = 1
    while True:
        t = k * dt
        if k > 0:
            moving = world.moving.positions_at(t)
            if k % n_sub == 0:
                out = planner.tick(t, pos[:, :2], vel[:, :2], moving)
                ticks += 1
        ts[k] = t
        p_rec[k] = pos
        v_rec[k] = vel
        s_rec[k] = out.status
        o_rec[k] = out.overridden
        m_rec[k] = moving
        since = detector.advance(t, bool(formed_mask(pos, goals, detector.criterion, vel)))
        if since is not None and t - since >= hold and t >= moving_done_s:
            exit_reason = "formed"
            break
        if kernels.max_abs(vel) > STALL_SPEED_M_S:
            still_since = None
        elif still_since is None:
            still_since = t
        if (
            since is None
            and still_since is not None
            and t - still_since >= sim.stall_stop_s
            and t >= moving_done_s
        ):
            exit_reason = "stalled"
            break
        if k >= n_steps:
            break
        pos, vel = model.step(out.setpoint_ned_m, out.vel_ff_ned_m_s, out.yaw_rad, dt)
        k += 1
    wall = time.perf_counter() - wall0
    escapes = getattr(planner, "escapes", None)
    logger.debug(
        "%s/%s: %s at t=%.2f s after %d ticks (%.3f s wall)",
        scenario.name,
        name,
        exit_reason,
        k * dt,
        ticks,
        wall,
    )
    return SimResult(
        scenario=scenario,
        algorithm=name,
        t_s=ts[: k + 1].copy(),
        pos_ned_m=p_rec[: k + 1].copy(),
        vel_ned_m_s=v_rec[: k + 1].copy(),
        status=s_rec[: k + 1].copy(),
        overridden=o_rec[: k + 1].copy(),
        moving_ne_m=m_rec[: k + 1].copy(),
        exit=exit_reason,
        ticks=ticks,
        wall_time_s=wall,
        escapes=None if escapes is None else np.array(escapes),
        energy_j=model.energy_j,
    )

"""Metrics of a simulated run, and the lower bound on the time to formation.

* **Formation times** come from the one formation detector (``fcdapf_mav.formation_detector``,
  criterion = the scenario's ``metrics`` section): **first formed** (``first_formed_s``) is the
  start of the first formed interval that held for ``dwell_s``; **settled** (``settled_s``) is the
  start of the final formed interval, lasting to the end of the run and at least ``dwell_s`` (a
  formation broken later by a moving obstacle is not settled); **held fraction** is the fraction of
  the time after first formed during which the formation held. A run is ``formed`` when it ends
  settled, and its ``ratio`` to the bound uses the settled time.
* **Path length** per vehicle: sum of horizontal displacements (m).
* **Separations**: minimum centre-to-centre distance between vehicles; minimum distance from a
  vehicle centre to the *raw* (not inflated) surface of any static or moving obstacle (m).
* **Collisions**: vehicle pairs closer than two vehicle radii, vehicles closer than one vehicle
  radius to a raw obstacle surface; counted as separate events (entries into contact).
* **Lower bound**: each vehicle flies its shortest path around the obstacles inflated by the safety
  radius (``visibility.py``: a rigorous lower bound on the length) at the cruise speed with the
  acceleration limit, from rest to rest, less the formation tolerance (a vehicle counts as arrived
  ``tolerance_m`` short of its slot); moving obstacles and the other vehicles are ignored, which
  can only shorten it. The formation bound is the slowest vehicle's time; ``ratio`` = time / bound.
  It bounds flight at the cruise speed: a vehicle that outruns its cruise speed (the position
  loop adds to the feed-forward) can beat it by a few per cent.
* **Effort**: the integral of the acceleration norm (``delta_v_m_s``, a kinematic proxy), and the
  model's energy when it provides one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcdapf_mav.formation_detector import FormationStatus, detect
from fcdapf_mav.planner.scenario import Scenario
from fcdapf_mav.planner.sim import SimResult
from fcdapf_mav.planner.visibility import rest_to_rest_time_s, shortest_path_lengths


@dataclass(frozen=True, eq=False)
class RunMetrics:
    """Metrics of one run (N vehicles)."""

    scenario: str
    algorithm: str
    formed: bool
    """The run ends settled (``settled_s`` is finite)."""
    settled_s: float
    """Start of the final formed interval, lasting to the end and ``dwell_s`` (s); else ``nan``."""
    first_formed_s: float
    """Start of the first formed interval that held for ``dwell_s`` (s); ``nan`` if none."""
    held_fraction: float
    """Fraction of the time after ``first_formed_s`` with the formation held; ``nan`` if none."""
    bound_s: float
    """Lower bound on the time to formation (s)."""
    ratio: float
    """``settled_s / bound_s``; ``nan`` if not formed."""
    path_length_m: np.ndarray
    """(N,) flown path length (m)."""
    shortest_path_m: np.ndarray
    """(N,) lower bound on each vehicle's path length (m)."""
    min_vehicle_separation_m: float
    min_obstacle_clearance_m: float
    vehicle_collisions: int
    obstacle_collisions: int
    safety_violations: int
    """Samples with a vehicle centre closer than the safety radius to a raw obstacle surface."""
    delta_v_m_s: np.ndarray
    """(N,) integral of |acceleration| (m/s)."""
    energy_j: np.ndarray | None
    escapes: np.ndarray | None
    overrides: int
    """Ticks where the final safety check replaced a setpoint (summed over vehicles)."""
    sim_time_s: float
    wall_time_s: float


def formation_status(result: SimResult) -> FormationStatus:
    """The formation detector run over the whole recorded track (module doc)."""
    return detect(
        result.t_s,
        result.pos_ned_m,
        result.goals_ne_m,
        result.scenario.metrics.criterion,
        result.vel_ned_m_s,
    )


def formation_times(result: SimResult) -> tuple[float, float]:
    """``(first_formed_s, settled_s)``; ``nan`` where not reached (module doc)."""
    st = formation_status(result)
    return _nan(st.first_formed_s), _nan(st.settled_s)


def _nan(x: float | None) -> float:
    return float("nan") if x is None else float(x)


def lower_bound(scenario: Scenario) -> tuple[float, np.ndarray]:
    """``(bound_s, shortest_path_m (N,))``: the formation-time lower bound (module doc)."""
    world = scenario.world
    lengths = shortest_path_lengths(
        world.static, world.safety_radius_m, scenario.starts_ne_m, scenario.goals_ne_m
    )
    to_fly = np.maximum(lengths - scenario.metrics.tolerance_m, 0.0)
    times = rest_to_rest_time_s(
        to_fly, scenario.params.cruise_speed_m_s, scenario.sim.max_accel_m_s2
    )
    return float(np.max(times)), lengths


def _contact_events(contact: np.ndarray) -> int:
    """Number of False -> True transitions along axis 0 of a ``(T, ...)`` bool array."""
    c = contact.reshape(contact.shape[0], -1).astype(np.int8)
    starts = np.diff(np.vstack([np.zeros((1, c.shape[1]), np.int8), c]), axis=0) == 1
    return int(starts.sum())


def compute_metrics(result: SimResult, bound: tuple[float, np.ndarray] | None = None) -> RunMetrics:
    """All metrics of ``result``; pass ``bound`` (from :func:`lower_bound`) to reuse it."""
    sc = result.scenario
    world = sc.world
    pos = result.pos_ned_m[:, :, :2]
    n = sc.n
    st = formation_status(result)
    first, final = _nan(st.first_formed_s), _nan(st.settled_s)
    bound_s, shortest = bound if bound is not None else lower_bound(sc)
    path = np.linalg.norm(np.diff(pos, axis=0), axis=-1).sum(axis=0)

    if n > 1:
        iu, ju = np.triu_indices(n, k=1)
        d_vv = np.linalg.norm(pos[:, iu] - pos[:, ju], axis=-1)
        min_vv = float(d_vv.min())
        vv_coll = _contact_events(d_vv < 2.0 * world.vehicle_radius_m)
    else:
        min_vv, vv_coll = float("inf"), 0
    clear = np.full(pos.shape[:2], np.inf)
    if len(world.static):
        clear = np.minimum(clear, world.static.signed_distance(pos).min(axis=-1))
    if len(world.moving):
        d = np.linalg.norm(pos[:, :, None, :] - result.moving_ne_m[:, None], axis=-1)
        clear = np.minimum(clear, (d - world.moving.radii_m).min(axis=-1))
    obs_coll = _contact_events(clear < world.vehicle_radius_m)
    safety_viol = int(np.sum(clear < world.safety_radius_m - 1e-9))

    delta_v = np.linalg.norm(np.diff(result.vel_ned_m_s, axis=0), axis=-1).sum(axis=0)
    tick_rows = result.overridden[:: _samples_per_tick(result)]
    return RunMetrics(
        scenario=sc.name,
        algorithm=result.algorithm,
        formed=bool(np.isfinite(final)),
        settled_s=final,
        first_formed_s=first,
        held_fraction=_nan(st.held_fraction),
        bound_s=bound_s,
        ratio=final / bound_s if np.isfinite(final) else float("nan"),
        path_length_m=path,
        shortest_path_m=shortest,
        min_vehicle_separation_m=min_vv,
        min_obstacle_clearance_m=float(clear.min()),
        vehicle_collisions=vv_coll,
        obstacle_collisions=obs_coll,
        safety_violations=safety_viol,
        delta_v_m_s=delta_v,
        energy_j=result.energy_j,
        escapes=result.escapes,
        overrides=int(np.sum(tick_rows)),
        sim_time_s=float(result.t_s[-1]),
        wall_time_s=result.wall_time_s,
    )


def _samples_per_tick(result: SimResult) -> int:
    return max(1, round(result.scenario.params.planner_period_s / result.scenario.sim.dt_s))

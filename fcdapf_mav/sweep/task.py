"""One run of a sweep: a generated scenario flown by one algorithm on one vehicle model.

:func:`run_one` is what a Dask worker executes. It is a plain function of plain data (the
scenario mapping travels, not a :class:`Scenario`), returns one flat row (the Parquet columns of
``store.SCHEMA``) and never raises for a failing run: an exception becomes a row with ``status =
"error"`` so a sweep always accounts for every run.

**Failure mode** of a run, in this order: ``collision`` (any vehicle-vehicle or vehicle-obstacle
contact, formed or not), ``trapped`` (not formed, and at the end some vehicle outside the
tolerance of its slot has not come ``TRAPPED_PROGRESS_M`` closer to it over the last
``TRAPPED_WINDOW_S``: a local minimum or a wall it cannot leave), ``timeout`` (not formed
otherwise: still on its way, circling, or its formation broken at the end), ``none`` (formed).
"""

from __future__ import annotations

import logging
import math
import time
import traceback
from typing import TYPE_CHECKING, Any

import numpy as np

from fcdapf_mav.sweep.generator import GeneratedScenario
from fcdapf_mav.sweep.spec import RunKey

if TYPE_CHECKING:
    from fcdapf_mav.planner.metrics import RunMetrics
    from fcdapf_mav.planner.sim import SimResult

logger = logging.getLogger(__name__)

TRAPPED_WINDOW_S = 10.0
"""Look-back (s) of the trapped test."""
TRAPPED_PROGRESS_M = 0.5
"""Progress (m) toward the slot below which a vehicle counts as trapped over the look-back."""


def failure_mode(
    formed: bool,
    collisions: int,
    t_s: np.ndarray,
    dist_to_slot_m: np.ndarray,
    tolerance_m: float,
) -> tuple[str, int]:
    """``(mode, trapped vehicles)`` of a run (module doc); ``dist_to_slot_m`` is ``(T, N)``."""
    back = int(np.searchsorted(t_s, t_s[-1] - TRAPPED_WINDOW_S))
    out = dist_to_slot_m[-1] > tolerance_m
    stuck = out & (dist_to_slot_m[back] - dist_to_slot_m[-1] < TRAPPED_PROGRESS_M)
    n_trapped = int(stuck.sum()) if not formed else 0
    if collisions:
        return "collision", n_trapped
    if formed:
        return "none", 0
    return ("trapped" if n_trapped else "timeout"), n_trapped


def run_one(
    gen: GeneratedScenario,
    algorithm: str,
    model: str,
    out_dir: str | None = None,
    mavlink_logs: str = "tlog",
) -> dict[str, Any]:
    """Fly ``gen`` with ``algorithm`` on ``model`` (``point_mass`` | ``fleet_model`` |
    ``mavlink``); one row. A ``mavlink`` run keeps its logs (``mavlink_logs``, see
    ``sweep/mavlink.py``) in ``out_dir / RunKey.mavlink_dir`` (``out_dir`` as the worker sees
    it; None: a temporary folder)."""
    key = RunKey(gen.index, algorithm, model)
    row: dict[str, Any] = {
        "run_id": key.run_id,
        "scenario_id": gen.scenario_id,
        "scenario_index": gen.index,
        "algorithm": algorithm,
        "model": model,
        "bound_s": gen.bound_s,
        "shortest_path_m": list(gen.shortest_path_m),
        **gen.features,
    }
    wall0 = time.perf_counter()
    try:
        if model == "mavlink":
            from fcdapf_mav.sweep.mavlink import fly_mavlink

            row.update(fly_mavlink(gen, algorithm, key, out_dir, mavlink_logs))
        else:
            row.update(_fly(gen, algorithm, model))
        row["status"], row["error"] = "ok", None
    except Exception as exc:
        logger.warning("%s failed: %s", key.run_id, exc)
        row["status"] = "error"
        row["error"] = "".join(traceback.format_exception_only(exc)).strip()[:2000]
    row["wall_time_s"] = time.perf_counter() - wall0
    return row


def _fly(gen: GeneratedScenario, algorithm: str, model: str) -> dict[str, Any]:
    from fcdapf_mav.planner.fuzzy import default_surface
    from fcdapf_mav.planner.metrics import compute_metrics
    from fcdapf_mav.planner.sim import simulate

    sc = gen.scenario()
    if model == "fleet_model":
        from fcdapf_mav.planner.fleet_model import FleetModel

        vehicle_model = FleetModel(sc.n)
    elif model == "point_mass":
        vehicle_model = None
    else:
        raise ValueError(f"model = {model!r}: expected 'point_mass' or 'fleet_model'")
    res = simulate(sc, algorithm, model=vehicle_model, surface=default_surface())
    return metric_columns(
        gen, res, compute_metrics(res, (gen.bound_s, np.asarray(gen.shortest_path_m)))
    )


def metric_columns(gen: GeneratedScenario, res: SimResult, m: RunMetrics) -> dict[str, Any]:
    """The metric columns of a row from a run's trajectories ``res`` and their metrics ``m``
    (the offline simulator's, or a MAVLink run's telemetry resampled as one)."""
    sc = res.scenario
    dist = np.linalg.norm(res.pos_ned_m[:, :, :2] - sc.goals_ne_m[None], axis=-1)
    collisions = m.vehicle_collisions + m.obstacle_collisions
    mode, n_trapped = failure_mode(m.formed, collisions, res.t_s, dist, sc.metrics.tolerance_m)
    path = m.path_length_m
    shortest = np.asarray(gen.shortest_path_m)
    return {
        "exit": res.exit,
        "formed": m.formed,
        "success": m.formed and collisions == 0,
        "failure_mode": mode,
        "trapped_vehicles": n_trapped,
        "first_formed_s": _opt(m.first_formed_s),
        "settled_s": _opt(m.settled_s),
        "held_fraction": _opt(m.held_fraction),
        "ratio": _opt(m.ratio),
        "ratio_first": _opt(m.first_formed_s / gen.bound_s),
        "path_length_m": path.tolist(),
        "path_length_total_m": float(path.sum()),
        "path_ratio": float(path.sum() / shortest.sum()) if shortest.sum() > 0 else None,
        "min_vehicle_separation_m": _opt(m.min_vehicle_separation_m),
        "min_obstacle_clearance_m": _opt(m.min_obstacle_clearance_m),
        "vehicle_collisions": m.vehicle_collisions,
        "obstacle_collisions": m.obstacle_collisions,
        "safety_violations": m.safety_violations,
        "escapes": None if m.escapes is None else int(np.sum(m.escapes)),
        "overrides": m.overrides,
        "delta_v_total_m_s": float(np.sum(m.delta_v_m_s)),
        "energy_total_j": None if m.energy_j is None else float(np.sum(m.energy_j)),
        "sim_time_s": m.sim_time_s,
    }


def _opt(x: float) -> float | None:
    """``None`` for NaN / inf (Parquet null), else the float."""
    return float(x) if math.isfinite(x) else None

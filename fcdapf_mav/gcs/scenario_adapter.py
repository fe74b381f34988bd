"""The one place where the ground station meets the planner library.

* :func:`load` - the mission's ``scenario`` (a file name relative to the mission, or an inline
  mapping in the planner's scenario format) through ``fcdapf_mav.planner.scenario``; its
  ``ScenarioError`` becomes a :class:`~fcdapf_mav.gcs.mission.MissionError` whose key path is
  prefixed with ``scenario.`` so it points into the mission file;
* :func:`make_planner` - the scenario's algorithm, wrapped as :class:`GcsPlanner`;
* :func:`make_guard` - the final setpoint check (map box, altitude band, static obstacles);
* :func:`export_context` - names, slots, map and tolerances for the log export.

The planner's ``tick`` takes the moving obstacles it has *observed* in ``world.moving`` order;
the ground station observes them only as ADSB_VEHICLE traffic, whose ICAO address is
``ADSB_ICAO_BASE + j`` for moving obstacle ``j`` (the emulator's convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ADSB_ICAO_BASE = 0xFCD000
"""ICAO address of moving obstacle 0 as published by the emulator (j-th: base + j)."""


def _scenario_module() -> Any:
    from fcdapf_mav.planner import scenario

    return scenario


def load(raw: Any, key: str, source: str, base_dir: Path | None) -> Any:
    """Validate the mission's scenario with the planner's loader."""
    from fcdapf_mav.gcs.mission import MissionError
    from fcdapf_mav.planner.errors import PlannerError, ScenarioError

    sc = _scenario_module()
    try:
        if isinstance(raw, str):
            path = Path(raw)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            if not path.is_file():
                raise MissionError(
                    key,
                    raw,
                    "the path of a planner scenario file (relative to "
                    "the mission file) or an inline scenario mapping",
                    source,
                )
            scenario = sc.load_scenario(path)
            check_reachable(scenario, key, source)
            return scenario
        if isinstance(raw, dict):
            scenario = sc.scenario_from_mapping(raw, source=source)
            check_reachable(scenario, key, source)
            return scenario
    except ScenarioError as exc:
        inner = exc.key_path
        where = f"{key}.{inner}" if isinstance(raw, dict) else f"{key} ({exc.source}): {inner}"
        raise MissionError(where, exc.value, exc.expected, source) from None
    except PlannerError as exc:
        raise MissionError(
            key, "<scenario>", f"a scenario the planner accepts ({exc})", source
        ) from None
    raise MissionError(key, raw, "a scenario file name or an inline scenario mapping", source)


def explicit_planner_period_s(raw: Any, base_dir: Path | None) -> float | None:
    """``algorithm.params.planner_period_s`` as written in the mission's scenario (inline or
    file), or None when the scenario leaves it to the default. Call after :func:`load`."""
    doc = raw
    if isinstance(raw, str):
        path = Path(raw)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    try:
        value = doc["algorithm"]["params"]["planner_period_s"]
    except (KeyError, TypeError):
        return None
    return float(value)


def with_planner_period(scenario: Any, period_s: float) -> Any:
    """The scenario with the planner ticking every ``period_s`` (the ground station's planning
    period); the offline-simulator step is shrunk to a divisor of it if needed."""
    from dataclasses import replace

    params = replace(scenario.params, planner_period_s=period_s)
    dt = float(scenario.sim.dt_s)
    ratio = period_s / dt
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        first = max(1, math.ceil(ratio - 1e-9))
        # prefer a step the 12-state model can take (a multiple of its 2 ms physics step)
        steps = [k for k in range(first, first + 64) if _is_multiple(period_s / k, 0.002)]
        dt = period_s / (steps[0] if steps else first)
    return replace(scenario, params=params, sim=replace(scenario.sim, dt_s=dt))


def _is_multiple(x: float, step: float) -> bool:
    k = round(x / step)
    return k >= 1 and abs(k * step - x) <= 1e-9


def check_reachable(scenario: Any, key: str, source: str) -> None:
    """Every goal must be reachable from its vehicle's start through free cells (geodesic)."""
    from fcdapf_mav.gcs.mission import MissionError
    from fcdapf_mav.planner.geodesic import geodesic_distance

    w = scenario.world
    free = ~w.static_occupancy()
    shape = np.array(w.grid.shape) - 1
    for i, v in enumerate(scenario.vehicles):
        goal = np.minimum(w.grid.cell_of(np.asarray(scenario.goals_ne_m[i])), shape)
        start = np.minimum(w.grid.cell_of(np.asarray(v.start_ne_m)), shape)
        dist = geodesic_distance(free, (int(goal[0]), int(goal[1])), w.grid.cell_m)
        if not np.isfinite(dist[int(start[0]), int(start[1])]):
            xy = scenario.frame.from_ne(np.asarray(scenario.goals_ne_m[i])).round(2).tolist()
            raise MissionError(
                f"{key}.vehicles[{i}].goal_cells",
                xy,
                f"a goal reachable from {v.name}'s start through cells free of the inflated "
                "static obstacles (the goal is walled in)",
                source,
            )


def vehicle_names(scenario: Any) -> list[str]:
    """Vehicle names in scenario order."""
    return [str(v.name) for v in scenario.vehicles]


@dataclass
class GcsPlanner:
    """The scenario's algorithm as the runner uses it (map frame, metres, seconds)."""

    algorithm: Any
    altitude_m: float
    slots_ne_m: np.ndarray
    """(N, 2) formation slots (goals) of the vehicles in mission order."""
    n_moving: int
    period_s: float
    last: Any = None

    def step(
        self,
        t_s: float,
        pos_ne_m: np.ndarray,
        vel_ne_m_s: np.ndarray,
        traffic: dict[int, np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Setpoints from positions/velocities ``(N, 2)`` and observed traffic.

        Returns position setpoints ``(N, 2)`` (m), velocity feed-forward ``(N, 2)`` (m/s) and
        yaw ``(N,)`` (rad).

        ``traffic`` maps ICAO address -> map NED position (3,); unknown addresses are ignored.
        """
        moving = None
        if self.n_moving:
            moving = np.full((self.n_moving, 2), np.nan)
            for icao, pos in traffic.items():
                j = icao - ADSB_ICAO_BASE
                if 0 <= j < self.n_moving:
                    moving[j] = pos[:2]
        out = self.algorithm.tick(t_s, pos_ne_m, np.nan_to_num(vel_ne_m_s), moving)
        self.last = out
        return out.setpoint_ned_m[:, :2], out.vel_ff_ned_m_s[:, :2], out.yaw_rad


def make_planner(mission: Any) -> GcsPlanner:
    """Build the scenario's algorithm."""
    sc = mission.scenario
    algo = sc.make_planner() if hasattr(sc, "make_planner") else _scenario_module().make_planner(sc)
    world = algo.world
    period = float(getattr(getattr(algo, "params", None), "planner_period_s", 0.1))
    return GcsPlanner(
        algorithm=algo,
        altitude_m=float(world.altitude_m),
        slots_ne_m=np.asarray(algo.goals_ne_m, dtype=np.float64).copy(),
        n_moving=len(world.moving),
        period_s=period,
    )


def world_of(mission: Any) -> Any:
    """The planner ``World`` of the mission's scenario."""
    return mission.scenario.world


def make_guard(mission: Any) -> Any:
    """Final setpoint check: map box (with a 1 mm tolerance), altitude band, static obstacles."""
    from fcdapf_mav.gcs.safety import Geofence, SetpointGuard

    w = world_of(mission)
    o = np.asarray(w.grid.origin, dtype=np.float64)
    size = np.asarray(w.grid.size_ne_m, dtype=np.float64)
    fence = Geofence(
        o[0] - 1e-3,
        o[0] + size[0] + 1e-3,
        o[1] - 1e-3,
        o[1] + size[1] + 1e-3,
        alt_min_m=-0.5,
        alt_max_m=float(w.altitude_m) + 10.0,
    )
    static = w.static
    return SetpointGuard(
        fence=fence,
        margin_m=float(w.vehicle_radius_m),
        signed_distance=(static.signed_distance if len(static) else None),
    )


def export_context(mission: Any) -> Any:
    """:class:`~fcdapf_mav.logs.context.ExportContext` of the mission."""
    from fcdapf_mav.logs.context import CircleObstacle, ExportContext
    from fcdapf_mav.planner.obstacles import CircleObstacle as PlannerCircle

    sc = mission.scenario
    w = sc.world
    planner = make_planner(mission)
    names, goals = {}, {}
    for i, v in enumerate(mission.vehicles):
        sysid = v.sysid if v.sysid is not None else i + 1
        names[sysid] = v.name
        goals[sysid] = (float(planner.slots_ne_m[i, 0]), float(planner.slots_ne_m[i, 1]))
    o = np.asarray(w.grid.origin, dtype=np.float64)
    size = np.asarray(w.grid.size_ne_m, dtype=np.float64)
    circles = tuple(
        CircleObstacle(float(ob.centre_ne_m[0]), float(ob.centre_ne_m[1]), float(ob.radius_m))
        for ob in w.static.obstacles
        if isinstance(ob, PlannerCircle)
    )
    return ExportContext(
        names=names,
        goals_ne_m=goals,
        tolerance_m=mission.tolerance_m,
        settle_speed_m_s=mission.settle_speed_m_s,
        dwell_s=mission.dwell_s,
        safety_distance_m=float(
            getattr(
                getattr(planner.algorithm, "params", None),
                "min_separation_m",
                2 * w.vehicle_radius_m,
            )
        ),
        home=mission.home,
        map_ne_m=(float(o[0]), float(o[0] + size[0]), float(o[1]), float(o[1] + size[1])),
        obstacles=circles,
    )

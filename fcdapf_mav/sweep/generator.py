"""Seeded scenario generator: valid scenarios only, each with its shortest-path lower bound.

Scenario ``i`` of a sweep is drawn from ``numpy.random.default_rng([seed, i])`` alone, so it is
the same whatever else is drawn (on any machine, in any order, in a sweep of any size). A draw is
rejected and redrawn from the same stream until it is valid:

* the scenario loader accepts it (starts, goals and V slots inside the map, outside every
  obstacle inflated by the safety radius, apart from each other: ``planner.scenario``);
* every start is at least ``min_travel_m`` from every goal, and starts are ``start_separation_m``
  apart;
* every vehicle can reach its slot on the planning grid (16-neighbour geodesic distance through
  free cells, mixed cells occupied: what the planners see), and the continuous lower bound is
  finite;
* no moving obstacle starts on a vehicle or ends (it holds at the far edge) on a slot.

The scenario is produced as the same mapping a mission file holds (``planner.scenario`` format,
1 m per paper cell, so cells are metres), so any generated scenario can be written out as YAML and
flown by ``fcdapf-gcs`` or the experiments unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fcdapf_mav.planner.errors import ScenarioError
from fcdapf_mav.planner.formation import v_slots_for_heading
from fcdapf_mav.planner.geodesic import geodesic_distance
from fcdapf_mav.planner.metrics import lower_bound
from fcdapf_mav.planner.scenario import Scenario, scenario_from_mapping
from fcdapf_mav.sweep.errors import GeneratorError
from fcdapf_mav.sweep.spec import GeneratorSpec, Range, SimPolicy

ALTITUDE_M = 10.0
"""Flight altitude of every generated scenario (m)."""


@dataclass(frozen=True)
class GeneratedScenario:
    """A valid scenario (as a mission mapping), its features and its lower bound."""

    scenario_id: str
    index: int
    mapping: dict[str, Any]
    """The ``planner.scenario`` mapping (YAML-ready)."""
    bound_s: float
    """Lower bound on the time to formation (s), ``planner.metrics.lower_bound``."""
    shortest_path_m: tuple[float, ...]
    """Per vehicle, lower bound on the path length (m)."""
    features: dict[str, Any] = field(default_factory=dict)
    """What the report groups by: map side, counts, density, formation kind, ..."""
    attempts: int = 1

    def scenario(self) -> Scenario:
        """The validated :class:`Scenario` (cheap: the mapping is known to be valid)."""
        return scenario_from_mapping(self.mapping, source=self.scenario_id)


def _uniform(rng: np.random.Generator, r: Range) -> float:
    return float(rng.uniform(r.lo, r.hi)) if r.hi > r.lo else float(r.lo)


def _integer(rng: np.random.Generator, r: Range) -> int:
    return int(rng.integers(int(r.lo), int(r.hi) + 1))


def _cells(ne: np.ndarray) -> list[float]:
    """(north, east) metres -> paper cells [x east, y north] (1 m per cell, origin 0)."""
    return [round(float(ne[1]), 3), round(float(ne[0]), 3)]


def _draw_static(
    rng: np.random.Generator, g: GeneratorSpec, side: float
) -> tuple[list[dict[str, Any]], float]:
    """Obstacles until the raw covered fraction reaches the drawn density (or the count cap)."""
    st = g.static
    target = _uniform(rng, st.density)
    centres = (np.arange(int(side)) + 0.5)[:, None]
    nn, ee = np.broadcast_arrays(centres, centres.T)
    covered = np.zeros(nn.shape, bool)
    out: list[dict[str, Any]] = []
    while covered.mean() < target and len(out) < st.max_count:
        r = _uniform(rng, st.radius_m)
        c = rng.uniform(0.0, side, 2)
        if rng.random() < st.box_fraction:
            half = np.array([r, r * rng.uniform(0.25, 1.0)])
            a = rng.uniform(0.0, math.pi)
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
            verts = c + corners @ rot.T
            out.append({"type": "polygon", "vertices_cells": [_cells(v) for v in verts]})
            local = np.stack([nn - c[0], ee - c[1]], axis=-1) @ rot
            covered |= np.all(np.abs(local) <= half, axis=-1)
        else:
            out.append({"type": "circle", "centre_cells": _cells(c), "radius_cells": round(r, 3)})
            covered |= np.hypot(nn - c[0], ee - c[1]) <= r
    return out, float(covered.mean())


def _draw_formation(
    rng: np.random.Generator, g: GeneratorSpec, side: float
) -> tuple[dict[str, Any], np.ndarray, dict[str, Any]] | None:
    """``(formation section, goals (N, 2) NE m with the leader first, features)``, or ``None``
    if this draw has no room for them."""
    fm = g.formation
    spacing = _uniform(rng, fm.spacing_m)
    if rng.random() < fm.v_fraction:
        per_side = _integer(rng, fm.followers_per_side)
        n = 1 + 2 * per_side - int(rng.integers(0, 2))  # symmetric, or one short on the right
        heading = float(rng.uniform(0.0, 360.0))
        half = _uniform(rng, fm.half_angle_deg)
        leader = rng.uniform(0.0, side, 2)
        slots = v_slots_for_heading(
            leader, n // 2, (n - 1) // 2, spacing, math.radians(heading), math.radians(half)
        )
        section = {
            "type": "v",
            "spacing_cells": round(spacing, 3),
            "heading_deg": round(heading, 3),
            "half_angle_deg": round(half, 3),
            "assign": "hungarian",
        }
        feats = {"formation": "v", "followers_left": n // 2, "followers_right": (n - 1) // 2}
        return section, slots, {**feats, "heading_deg": heading}  # row 0 is the leader
    n = _integer(rng, fm.vehicles)
    goals = [rng.uniform(0.0, side, 2)]
    for _ in range(100 * n):
        if len(goals) == n:
            break
        p = rng.uniform(0.0, side, 2)
        if min(np.hypot(*(p - q)) for q in goals) >= spacing:
            goals.append(p)
    if len(goals) < n:
        return None
    feats = {"formation": "explicit", "followers_left": 0, "followers_right": 0}
    return {"type": "explicit"}, np.array(goals), {**feats, "heading_deg": float("nan")}


def _draw_starts(
    rng: np.random.Generator, g: GeneratorSpec, side: float, goals: np.ndarray, sc_free: Any
) -> np.ndarray | None:
    """Start positions, or ``None`` if this draw has no room for them."""
    starts: list[np.ndarray] = []
    for _ in range(200 * len(goals)):
        p = rng.uniform(1.0, side - 1.0, 2)
        if np.min(np.hypot(*(goals - p).T)) < g.min_travel_m or not sc_free(p):
            continue
        if starts and min(np.hypot(*(p - q)) for q in starts) < g.start_separation_m:
            continue
        starts.append(p)
        if len(starts) == len(goals):
            return np.array(starts)
    return None


def _draw_moving(
    rng: np.random.Generator, g: GeneratorSpec, side: float, starts: np.ndarray, goals: np.ndarray
) -> list[dict[str, Any]]:
    out = []
    for _ in range(_integer(rng, g.moving.count)):
        r = _uniform(rng, g.moving.radius_m)
        axis = int(rng.integers(0, 2))
        a, b = rng.uniform(r + 1.0, side - r - 1.0, 2)
        ends = np.array([[r + 1.0, a], [side - r - 1.0, b]])
        if rng.random() < 0.5:
            ends = ends[::-1]
        if axis == 1:
            ends = ends[:, ::-1]
        clear = r + g.safety_radius_m + 3.0
        if np.min(np.hypot(*(starts - ends[0]).T)) < clear:
            continue
        if np.min(np.hypot(*(goals - ends[1]).T)) < clear:
            continue
        out.append(
            {
                "waypoints_cells": [_cells(ends[0]), _cells(ends[1])],
                "speed_m_s": round(_uniform(rng, g.moving.speed_m_s), 3),
                "radius_cells": round(r, 3),
                "start_time_s": 0.0,
                "loop": False,
            }
        )
    return out


def _reachable(sc: Scenario) -> bool:
    """Every vehicle's slot reachable from its start on the planning grid (module doc)."""
    grid = sc.world.grid
    free = ~sc.world.static_occupancy()
    start_cells = grid.cell_of(sc.starts_ne_m)
    goal_cells = grid.cell_of(sc.goals_ne_m)
    for i in range(sc.n):
        d = geodesic_distance(free, tuple(goal_cells[i]), grid.cell_m)
        if not math.isfinite(d[tuple(start_cells[i])]):
            return False
    return True


def generate_scenario(g: GeneratorSpec, sim: SimPolicy, seed: int, index: int) -> GeneratedScenario:
    """Scenario ``index`` of the sweep seeded ``seed`` (module doc); raises
    :class:`GeneratorError` when ``g.max_attempts`` draws are all invalid."""
    rng = np.random.default_rng([seed, index])
    sid = f"s{index:06d}"
    reasons: dict[str, int] = {}
    for attempt in range(1, g.max_attempts + 1):
        side = float(_integer(rng, g.map_side_m))
        static, density = _draw_static(rng, g, side)
        drawn = _draw_formation(rng, g, side)
        if drawn is None:
            reasons["no room for goals"] = reasons.get("no room for goals", 0) + 1
            continue
        formation, goals, feats = drawn
        probe = _mapping(sid, side, g, static, [], formation, goals, goals, sim.t_max_s, sim)
        try:
            occ_sc = scenario_from_mapping({**probe, "vehicles": probe["vehicles"][:1]}, sid)
        except ScenarioError as exc:
            key = "leader " + exc.key_path.split("[")[0]
            reasons[key] = reasons.get(key, 0) + 1
            continue
        occ = occ_sc.world.static_occupancy()
        grid = occ_sc.world.grid

        def free(p: np.ndarray, occ: np.ndarray = occ, grid: Any = grid) -> bool:
            return not occ[tuple(grid.cell_of(p[None])[0])]

        starts = _draw_starts(rng, g, side, goals, free)
        if starts is None:
            reasons["no room for starts"] = reasons.get("no room for starts", 0) + 1
            continue
        moving = _draw_moving(rng, g, side, starts, goals)
        doc = _mapping(sid, side, g, static, moving, formation, starts, goals, sim.t_max_s, sim)
        try:
            sc = scenario_from_mapping(doc, sid)
        except ScenarioError as exc:
            key = exc.key_path.split("[")[0]
            reasons[key] = reasons.get(key, 0) + 1
            continue
        if not _reachable(sc):
            reasons["unreachable"] = reasons.get("unreachable", 0) + 1
            continue
        bound_s, shortest = lower_bound(sc)
        if not math.isfinite(bound_s):
            reasons["no continuous path"] = reasons.get("no continuous path", 0) + 1
            continue
        doc["sim"]["t_max_s"] = round(sim.t_max_for(bound_s), 3)
        features = {
            "map_side_m": side,
            "n_vehicles": sc.n,
            "n_static": len(static),
            "n_moving": len(moving),
            "density": density,
            **feats,
        }
        return GeneratedScenario(
            sid, index, doc, float(bound_s), tuple(map(float, shortest)), features, attempts=attempt
        )
    raise GeneratorError(
        f"scenario {sid} (seed {seed}): no valid draw in {g.max_attempts} attempts "
        f"(rejections: {reasons}); widen the generator ranges (smaller density, larger map)"
    )


def _mapping(
    sid: str,
    side: float,
    g: GeneratorSpec,
    static: list[dict[str, Any]],
    moving: list[dict[str, Any]],
    formation: dict[str, Any],
    starts: np.ndarray,
    goals: np.ndarray,
    t_max_s: float,
    sim: SimPolicy,
) -> dict[str, Any]:
    """The mission mapping; for a V only the leader (vehicle 0) carries a goal."""
    vehicles = []
    for i, s in enumerate(starts):
        v: dict[str, Any] = {
            "name": f"v{i}",
            "role": "leader" if i == 0 else "follower",
            "start_cells": _cells(s),
        }
        if i == 0 or formation["type"] == "explicit":
            v["goal_cells"] = _cells(goals[i])
        vehicles.append(v)
    return {
        "name": sid,
        "description": f"generated scenario {sid}",
        "map": {
            "size_cells": [int(side), int(side)],
            "m_per_cell": 1.0,
            "altitude_m": ALTITUDE_M,
            "safety_radius_m": g.safety_radius_m,
            "vehicle_radius_m": g.vehicle_radius_m,
        },
        "obstacles": {"static": static, "moving": moving},
        "vehicles": vehicles,
        "formation": formation,
        "algorithm": {"name": "fcdapf", "params": {}},
        "sim": {"dt_s": sim.dt_s, "t_max_s": t_max_s, "stall_stop_s": sim.stall_stop_s},
    }

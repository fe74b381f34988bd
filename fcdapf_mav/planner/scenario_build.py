"""From a structurally valid scenario file to a :class:`Scenario`: every check that depends on
more than one value, each written once.

The file's structure (keys, types, single-value ranges, size limits) is already checked by its
model (``planner/scenario_file.py``). Here, in this order:

* static obstacles convex and overlapping the map; moving obstacles' waypoints inside it;
* the algorithm a registered one, its constants accepted by ``PlannerParams``;
* vehicle names unique; starts and goals inside the map and outside every static obstacle
  inflated by ``map.safety_radius_m``; exactly one leader; starts ``2 * vehicle_radius_m`` apart;
* formation: explicit goals for everyone, or the leader's goal, one pair of V angles, every V slot
  inside the map and free;
* goals ``min_separation_m`` apart;
* every goal reachable from its vehicle's start through free cells (what the planners see);
* ``sim.dt_s`` a divisor of the planner period, and the offline simulator's record
  (``t_max_s / dt_s`` steps times vehicles) within ``MAX_SIM_VEHICLE_STEPS``.

Each error is a :class:`ScenarioError` naming the key path, the value and what was expected.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import ndimage

from fcdapf_mav.fileformat.limits import MAX_SIM_VEHICLE_STEPS
from fcdapf_mav.planner.algorithms import PlannerParams
from fcdapf_mav.planner.algorithms.registry import available_algorithms
from fcdapf_mav.planner.errors import PlannerInputError, ScenarioError
from fcdapf_mav.planner.formation import assign_slots, v_slots
from fcdapf_mav.planner.grid import GridMap, PaperFrame, World
from fcdapf_mav.planner.obstacles import (
    CircleObstacle,
    MovingObstacle,
    MovingObstacleSet,
    ObstacleSet,
    PolygonObstacle,
    StaticObstacle,
)
from fcdapf_mav.planner.potential import PotentialParams
from fcdapf_mav.planner.scenario_file import (
    AlgorithmParams,
    CircleEntry,
    ScenarioFile,
    VFormation,
)
from fcdapf_mav.planner.scenario_spec import (
    FormationSpec,
    Scenario,
    VehicleSpec,
    steps_per_period,
)


class _Checks:
    """The scenario being built, with the grid and occupancy the point checks need."""

    def __init__(self, f: ScenarioFile, source: str) -> None:
        self.f, self.source = f, source
        mp = f.map
        self.frame = PaperFrame(m_per_cell=mp.m_per_cell, origin_ne_m=mp.origin_ned_m)
        nx, ny = mp.size_cells
        if not math.isfinite(max(nx, ny) * mp.m_per_cell + max(map(abs, mp.origin_ned_m))):
            raise self.fail(
                "map.m_per_cell", mp.m_per_cell, "a cell size that keeps the map finite"
            )
        self.grid = GridMap(
            n_north=ny, n_east=nx, cell_m=mp.m_per_cell, origin_ne_m=mp.origin_ned_m
        )
        self.occupancy = np.zeros(self.grid.shape, dtype=bool)

    def fail(self, path: str, value: Any, expected: str) -> ScenarioError:
        return ScenarioError(path, value, expected, self.source)

    def ne(self, xy: tuple[float, float]) -> tuple[float, float]:
        ne = self.frame.to_ne(np.asarray(xy))
        return (float(ne[0]), float(ne[1]))

    def cell(self, ne: np.ndarray) -> tuple[int, int]:
        """The cell of a point inside the map (one on the far edge belongs to the last cell)."""
        c = np.minimum(self.grid.cell_of(np.asarray(ne)), np.array(self.grid.shape) - 1)
        return (int(c[0]), int(c[1]))

    def map_text(self) -> str:
        nx, ny = self.f.map.size_cells
        return f"the map [0, {nx}] x [0, {ny}] cells"

    def free_point(self, xy: tuple[float, float], path: str) -> tuple[float, float]:
        """NED of ``xy``, which must be inside the map and outside the inflated obstacles."""
        ne = self.ne(xy)
        if not self.grid.contains(np.asarray(ne)):
            raise self.fail(path, list(xy), f"a point inside {self.map_text()}")
        if self.occupancy[self.cell(np.asarray(ne))]:
            raise self.fail(
                path,
                list(xy),
                "a point outside every static obstacle inflated by map.safety_radius_m "
                "(its cell is occupied)",
            )
        return ne


def build_scenario(f: ScenarioFile, source: str) -> Scenario:
    """The :class:`Scenario` of a structurally valid file (module doc); raises
    :class:`ScenarioError`."""
    c = _Checks(f, source)
    mp = f.map
    static = _static(c)
    moving = _moving(c)
    world = World(
        grid=c.grid,
        static=ObstacleSet.of(static),
        moving=MovingObstacleSet(tuple(moving)),
        safety_radius_m=mp.safety_radius_m,
        vehicle_radius_m=mp.vehicle_radius_m,
        sensor_range_m=mp.sensor_range_m,
        altitude_m=mp.altitude_m,
    )
    c.occupancy = world.static_occupancy()
    if f.algorithm.name not in available_algorithms():
        raise c.fail(
            "algorithm.name", f.algorithm.name, f"one of {', '.join(available_algorithms())}"
        )
    params = _params(c, f.algorithm.params)
    vehicles = _vehicles(c)
    leader = next(i for i, v in enumerate(vehicles) if v.role == "leader")
    formation, goals = _formation(c, vehicles, leader)
    near = _first_close_pair(goals, params.min_separation_m)
    if near is not None:
        i, k = near
        raise c.fail(
            f"vehicles[{i}] goal",
            goals[i].tolist(),
            f"at least min_separation_m = {params.min_separation_m} m from the goal of "
            f"vehicles[{k}]",
        )
    _check_reachable(c, vehicles, goals)
    _check_sim(c, params, len(vehicles))
    return Scenario(
        name=f.name,
        description=f.description,
        source=source,
        frame=c.frame,
        world=world,
        vehicles=tuple(vehicles),
        goals_ne_m=goals,
        leader_index=leader,
        formation=formation,
        algorithm=f.algorithm.name,
        params=params,
        metrics=f.metrics,
        sim=f.sim,
    )


def _static(c: _Checks) -> list[StaticObstacle]:
    out: list[StaticObstacle] = []
    lo = c.grid.origin
    hi = lo + c.grid.size_ne_m
    for j, o in enumerate(c.f.obstacles.static):
        path = f"obstacles.static[{j}]"
        try:
            if isinstance(o, CircleEntry):
                key, raw = f"{path}.centre_cells", list(o.centre_cells)
                ob: StaticObstacle = CircleObstacle(
                    c.ne(o.centre_cells), o.radius_cells * c.f.map.m_per_cell, o.k_repulsion
                )
            else:
                key, raw = f"{path}.vertices_cells", [list(v) for v in o.vertices_cells]
                ob = PolygonObstacle(tuple(c.ne(v) for v in o.vertices_cells), o.k_repulsion)
        except PlannerInputError as exc:  # a convexity test, or metres that overflow
            raise c.fail(key, raw, exc.expected) from None
        box = ObstacleSet.of([ob]).bounding_boxes()[0]
        if np.any(box[1] < lo) or np.any(box[0] > hi):
            raise c.fail(key, raw, f"an obstacle overlapping {c.map_text()} (this one is off it)")
        out.append(ob)
    return out


def _moving(c: _Checks) -> list[MovingObstacle]:
    out = []
    for j, o in enumerate(c.f.obstacles.moving):
        path = f"obstacles.moving[{j}]"
        wps = tuple(c.ne(w) for w in o.waypoints_cells)
        for k, wp in enumerate(wps):
            if not c.grid.contains(np.asarray(wp)):
                raise c.fail(
                    f"{path}.waypoints_cells[{k}]",
                    list(o.waypoints_cells[k]),
                    f"a point inside {c.map_text()}",
                )
        try:
            out.append(
                MovingObstacle(
                    waypoints_ne_m=wps,
                    speed_m_s=o.speed_m_s,
                    radius_m=o.radius_cells * c.f.map.m_per_cell,
                    start_time_s=o.start_time_s,
                    loop=o.loop,
                    k_repulsion=o.k_repulsion,
                )
            )
        except PlannerInputError as exc:  # metres that overflow
            raise c.fail(f"{path}.radius_cells", o.radius_cells, exc.expected) from None
    return out


def _params(c: _Checks, raw: AlgorithmParams) -> PlannerParams:  # type: ignore[valid-type]
    given = {k: getattr(raw, k) for k in raw.model_fields_set}
    pot_names = set(PotentialParams.__dataclass_fields__)
    pot = {k: v for k, v in given.items() if k in pot_names}
    plan = {k: v for k, v in given.items() if k not in pot_names}
    try:
        return PlannerParams(potential=PotentialParams(**pot), **plan)
    except PlannerInputError as exc:
        key = exc.name.split(".")[-1]
        raise c.fail(f"algorithm.params.{key}", exc.value, exc.expected) from None


def _vehicles(c: _Checks) -> list[VehicleSpec]:
    out: list[VehicleSpec] = []
    seen: set[str] = set()
    for i, v in enumerate(c.f.vehicles):
        path = f"vehicles[{i}]"
        if v.name in seen:
            raise c.fail(f"{path}.name", v.name, "a name not used by another vehicle")
        seen.add(v.name)
        start = c.free_point(v.start_cells, f"{path}.start_cells")
        goal = None if v.goal_cells is None else c.free_point(v.goal_cells, f"{path}.goal_cells")
        out.append(VehicleSpec(v.name, v.role, start, goal, v.k_att, v.k_repulsion))
    roles = [v.role for v in out]
    if roles.count("leader") != 1:
        shown: Any = roles if len(roles) <= 10 else f"{roles.count('leader')} leaders"
        raise c.fail("vehicles[*].role", shown, "exactly one 'leader'")
    min_start = 2.0 * c.f.map.vehicle_radius_m
    near = _first_close_pair(np.array([v.start_ne_m for v in out]), min_start)
    if near is not None:
        i, k = near
        raise c.fail(
            f"vehicles[{i}].start_cells",
            list(c.f.vehicles[i].start_cells),
            f"at least {min_start} m from vehicles[{k}] (2 x vehicle_radius_m)",
        )
    return out


def _first_close_pair(points: np.ndarray, min_m: float) -> tuple[int, int] | None:
    """The first ``(i, k)``, ``k < i``, in row order, of points ``(N, 2)`` closer than
    ``min_m``."""
    n = len(points)
    for i0 in range(0, n, 256):  # blocks of rows keep the distance matrix small for big fleets
        rows = points[i0 : i0 + 256]
        d = np.linalg.norm(rows[:, None, :] - points[None, :, :], axis=-1)
        close = (d < min_m) & (np.arange(n)[None, :] < np.arange(i0, i0 + len(rows))[:, None])
        hit = np.argwhere(close)
        if len(hit):
            return int(i0 + hit[0, 0]), int(hit[0, 1])
    return None


def _formation(
    c: _Checks, vehicles: list[VehicleSpec], leader: int
) -> tuple[FormationSpec, np.ndarray]:
    f = c.f.formation
    if not isinstance(f, VFormation):
        for i, v in enumerate(vehicles):
            if v.goal_ne_m is None:
                raise c.fail(
                    f"vehicles[{i}].goal_cells",
                    "<missing>",
                    "a goal for every vehicle with formation.type: explicit",
                )
        return FormationSpec(kind="explicit"), np.array(
            [v.goal_ne_m for v in vehicles], dtype=np.float64
        )
    lead = vehicles[leader]
    if lead.goal_ne_m is None:
        raise c.fail(
            f"vehicles[{leader}].goal_cells", "<missing>", "the leader's goal (the tip of the V)"
        )
    th1, th2 = _v_angles(c, f)
    n = len(vehicles)
    n_left, n_right = n // 2, (n - 1) // 2  # followers: ceil((n - 1) / 2) on the left
    spacing = c.frame.m_per_cell * f.spacing_cells
    slots = v_slots(np.asarray(lead.goal_ne_m), n_left, n_right, spacing, th1, th2)
    shown = f.model_dump(exclude_none=True)
    for s in range(1, n):
        xy = c.frame.from_ne(slots[s]).round(2).tolist()
        if not c.grid.contains(slots[s]):
            raise c.fail(
                "formation", shown, f"every V slot inside the map (slot {s} at {xy} cells is off)"
            )
        if c.occupancy[c.cell(slots[s])]:
            raise c.fail(
                "formation",
                shown,
                f"every V slot outside the inflated obstacles (slot {s} at {xy} cells)",
            )
    starts = np.array([v.start_ne_m for v in vehicles])
    if f.assign == "hungarian":
        slot_of = assign_slots(starts, slots, leader)
    else:
        order = [leader] + [i for i in range(n) if i != leader]
        # Followers in file order take L1, R1, L2, R2, ... (slot rows: 0, L1..Ln, R1..Rn).
        seq = [0] + [1 + k // 2 if k % 2 == 0 else 1 + n_left + k // 2 for k in range(n - 1)]
        slot_of = np.empty(n, dtype=np.intp)
        slot_of[order] = seq
    spec = FormationSpec("v", spacing_m=spacing, theta1_rad=th1, theta2_rad=th2, assign=f.assign)
    return spec, slots[slot_of]


def _v_angles(c: _Checks, f: VFormation) -> tuple[float, float]:
    """(theta1, theta2) (rad) from ``theta1_deg`` + ``theta2_deg`` or ``heading_deg`` (default
    0) + ``half_angle_deg``: one pair, never both."""
    if f.theta1_deg is not None or f.theta2_deg is not None:
        for key in ("heading_deg", "half_angle_deg"):
            if getattr(f, key) is not None:
                raise c.fail(
                    f"formation.{key}",
                    getattr(f, key),
                    "either heading_deg + half_angle_deg or theta1_deg + theta2_deg",
                )
        for key in ("theta1_deg", "theta2_deg"):
            if getattr(f, key) is None:
                raise c.fail(f"formation.{key}", "<missing>", "both theta1_deg and theta2_deg")
        return math.radians(f.theta1_deg), math.radians(f.theta2_deg)  # type: ignore[arg-type]
    if f.half_angle_deg is None:
        raise c.fail(
            "formation.half_angle_deg",
            "<missing>",
            "the V's half opening (with heading_deg), or theta1_deg + theta2_deg",
        )
    heading = math.radians(f.heading_deg or 0.0)
    half = math.radians(f.half_angle_deg)
    return heading + math.pi + half, heading + math.pi - half


def _check_reachable(c: _Checks, vehicles: list[VehicleSpec], goals: np.ndarray) -> None:
    """Every goal in its start's region of free cells.

    The planners move between free cells (mixed cells occupied) along the 16 moves of
    ``planner/geodesic.py``, each of which crosses only free cells that touch edge to edge; so a
    goal is reachable exactly when it lies in the start's 4-connected free region, found for all
    vehicles at once by one labelling.
    """
    labels, _ = ndimage.label(~c.occupancy)
    for i, v in enumerate(vehicles):
        if labels[c.cell(np.asarray(v.start_ne_m))] != labels[c.cell(goals[i])]:
            raise c.fail(
                f"vehicles[{i}].goal_cells",
                c.frame.from_ne(goals[i]).round(2).tolist(),
                f"a goal reachable from {v.name}'s start through cells free of the inflated "
                "static obstacles (the goal is walled in)",
            )


def _check_sim(c: _Checks, params: PlannerParams, n: int) -> None:
    sim = c.f.sim
    if steps_per_period(params.planner_period_s, sim.dt_s) is None:
        raise c.fail(
            "sim.dt_s",
            sim.dt_s,
            f"a divisor of algorithm.params.planner_period_s = {params.planner_period_s} s",
        )
    steps = sim.t_max_s / sim.dt_s
    if steps * n > MAX_SIM_VEHICLE_STEPS:
        raise c.fail(
            "sim.t_max_s",
            sim.t_max_s,
            f"at most {MAX_SIM_VEHICLE_STEPS * sim.dt_s / n:g} s: {n} vehicles x t_max_s / dt_s "
            f"steps within MAX_SIM_VEHICLE_STEPS = {MAX_SIM_VEHICLE_STEPS}",
        )

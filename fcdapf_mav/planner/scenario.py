"""Scenarios (experiments, missions) loaded from YAML and validated.

A scenario file has these top-level sections. ``map``, ``obstacles``, ``vehicles``, ``formation``
and ``algorithm`` describe the mission and are meant to be reused verbatim by the ground station's
mission file; ``metrics`` and ``sim`` only concern the offline simulator. Positions and sizes are in
the paper's map cells (keys ending in ``_cells``: paper ``x`` east, paper ``y`` north, see
``grid.PaperFrame``); everything else carries its SI unit in the key name.

.. code-block:: yaml

    name: exp1_static
    description: free text
    map:
      size_cells: [100, 100]        # paper x (east) by paper y (north)
      m_per_cell: 1.0               # metres per paper cell (also the planning cell size)
      origin_ned_m: [0.0, 0.0]      # NED (north, east) of paper (0, 0)
      altitude_m: 10.0              # constant flight altitude
      safety_radius_m: 1.5          # obstacle inflation
      vehicle_radius_m: 0.5         # collision radius of one vehicle
      sensor_range_m: .inf          # .inf = the paper's global view
    obstacles:
      static:
        - {type: circle, centre_cells: [25, 20], radius_cells: 6, k_repulsion: 0.2}
        - {type: polygon, vertices_cells: [[40, 60], [60, 60], [60, 63], [40, 63]]}
      moving:
        - {waypoints_cells: [[50, 90], [50, 10]], speed_m_s: 2.5, radius_cells: 3,
           start_time_s: 0.0, loop: false}
    vehicles:
      - {name: green, role: leader, start_cells: [25, 95], goal_cells: [50, 50]}
      - {name: yellow, role: follower, start_cells: [10, 10], goal_cells: [50, 40]}
    formation:
      type: explicit                # goals = vehicles[*].goal_cells
      # type: v                     # slots from the leader's goal_cells, eqs 13-16
      # spacing_cells: 14.142
      # heading_deg: 0.0            # with half_angle_deg, or give theta1_deg and theta2_deg
      # half_angle_deg: 45.0
      # assign: hungarian           # or "order": followers take L1, R1, L2, R2, ...
    algorithm:
      name: fcdapf                  # fcd | fcdapf | fcdapf_geo
      params: {k_att: 1.0, k_vehicle: 0.2}  # any PlannerParams / PotentialParams field
    metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
    sim: {dt_s: 0.02, t_max_s: 150.0, max_speed_m_s: 12.0, max_accel_m_s2: 3.0,
          kp_pos_1_s: 1.5, stop_hold_s: 3.0}

Every error is a :class:`ScenarioError` naming the key path (``vehicles[1].goal_cells``), the bad
value and what was expected; unknown keys are errors too, so a typo never silently becomes a
default.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fcdapf_mav.planner.algorithms import PlannerParams, PlanningAlgorithm, make_planner
from fcdapf_mav.planner.algorithms.registry import available_algorithms
from fcdapf_mav.planner.errors import PlannerInputError, ScenarioError
from fcdapf_mav.planner.formation import assign_slots, v_slots
from fcdapf_mav.planner.fuzzy import FuzzySurface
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

ROLES = ("leader", "follower")


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of the scenario (local NED metres)."""

    name: str
    role: str
    start_ne_m: tuple[float, float]
    goal_ne_m: tuple[float, float] | None
    k_att: float | None = None
    """Attraction constant of this vehicle (Fig. 5); ``None`` = algorithm default."""
    k_repulsion: float | None = None
    """Repulsion constant k_R of this vehicle felt by the others; ``None`` = default."""


@dataclass(frozen=True)
class FormationSpec:
    """How the goals are obtained: ``explicit`` goals, or a ``v`` formation (eqs 13-16)."""

    kind: str = "explicit"
    spacing_m: float | None = None
    theta1_rad: float | None = None
    theta2_rad: float | None = None
    assign: str = "hungarian"


@dataclass(frozen=True)
class MetricsSpec:
    """When the formation counts as reached."""

    tolerance_m: float = 1.0
    """Every vehicle within this distance of its slot (m)."""
    settle_speed_m_s: float = 0.3
    """... and slower than this (m/s) ..."""
    dwell_s: float = 1.0
    """... for at least this long (s)."""


@dataclass(frozen=True)
class SimSpec:
    """Offline simulator settings (kinematic point-mass vehicles)."""

    dt_s: float = 0.02
    """Integration step (s); the planner period must be a multiple of it."""
    t_max_s: float = 150.0
    """Give up after this long (s)."""
    max_speed_m_s: float = 12.0
    """Vehicle speed limit (m/s)."""
    max_accel_m_s2: float = 3.0
    """Vehicle horizontal acceleration limit (m/s^2)."""
    kp_pos_1_s: float = 1.5
    """Position-error gain of the vehicles' velocity command (1/s)."""
    stop_hold_s: float = 3.0
    """Stop once formed for this long and no obstacle moves any more (s)."""


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario in local NED metres."""

    name: str
    description: str
    source: str
    frame: PaperFrame
    world: World
    vehicles: tuple[VehicleSpec, ...]
    goals_ne_m: np.ndarray
    """(N, 2) goal (formation slot) of each vehicle after assignment (m)."""
    leader_index: int
    formation: FormationSpec
    algorithm: str
    params: PlannerParams
    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    sim: SimSpec = field(default_factory=SimSpec)

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.vehicles)

    @property
    def names(self) -> tuple[str, ...]:
        """Vehicle names in order."""
        return tuple(v.name for v in self.vehicles)

    @property
    def starts_ne_m(self) -> np.ndarray:
        """(N, 2) start positions (m)."""
        return np.array([v.start_ne_m for v in self.vehicles], dtype=np.float64)

    def k_att(self) -> np.ndarray:
        """(N,) attraction constants with defaults filled in."""
        d = self.params.potential.k_att
        return np.array([d if v.k_att is None else v.k_att for v in self.vehicles])

    def k_vehicle(self) -> np.ndarray:
        """(N,) vehicle repulsion constants with defaults filled in."""
        d = self.params.potential.k_vehicle
        return np.array([d if v.k_repulsion is None else v.k_repulsion for v in self.vehicles])

    def make_planner(
        self, algorithm: str | None = None, surface: FuzzySurface | None = None
    ) -> PlanningAlgorithm:
        """Build the scenario's planner (or ``algorithm``, by registry name)."""
        return make_planner(
            algorithm or self.algorithm,
            self.world,
            self.goals_ne_m,
            params=self.params,
            k_att=self.k_att(),
            k_vehicle=self.k_vehicle(),
            surface=surface,
        )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file; raises :class:`ScenarioError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError("<file>", str(path), f"a readable file ({exc.strerror})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(
            "<document>", str(exc).splitlines()[0], "valid YAML", str(path)
        ) from None
    return scenario_from_mapping(doc, source=str(path))


# --------------------------------------------------------------------------------------- reader
class _Reader:
    """Typed access to a nested mapping that raises :class:`ScenarioError` with the key path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, value: Any, expected: str) -> ScenarioError:
        return ScenarioError(path, value, expected, self.source)

    def mapping(self, value: Any, path: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(path, value, "a mapping")
        for key in value:
            if key not in allowed:
                raise self.fail(
                    f"{path}.{key}" if path else str(key),
                    value[key],
                    f"no such key (allowed: {', '.join(allowed)})",
                )
        return value

    def get(self, m: Mapping[str, Any], key: str, path: str, default: Any = ...) -> Any:
        if key in m:
            return m[key]
        if default is ...:
            raise self.fail(f"{path}.{key}" if path else key, "<missing>", "a value (required key)")
        return default

    def number(
        self,
        value: Any,
        path: str,
        *,
        lo: float = -math.inf,
        hi: float = math.inf,
        lo_open: bool = False,
        allow_inf: bool = False,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, value, "a number")
        x = float(value)
        if math.isnan(x) or (math.isinf(x) and not allow_inf):
            raise self.fail(path, value, "a finite number" + (" or .inf" if allow_inf else ""))
        if x < lo or (lo_open and x == lo) or x > hi:
            lo_txt = f"> {lo}" if lo_open else f">= {lo}"
            raise self.fail(path, value, f"a number {lo_txt} and <= {hi}")
        return x

    def integer(self, value: Any, path: str, lo: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise self.fail(path, value, f"an integer >= {lo}")
        return int(value)

    def point(self, value: Any, path: str) -> tuple[float, float]:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise self.fail(path, value, "a pair [x_cells, y_cells]")
        return (self.number(value[0], f"{path}[0]"), self.number(value[1], f"{path}[1]"))

    def text(self, value: Any, path: str, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(path, value, "a non-empty string")
        if choices is not None and value not in choices:
            raise self.fail(path, value, f"one of {', '.join(choices)}")
        return value

    def boolean(self, value: Any, path: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(path, value, "true or false")
        return value

    def seq(self, value: Any, path: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(path, value, "a list")
        return value


# --------------------------------------------------------------------------------------- loader
def scenario_from_mapping(doc: Any, source: str = "<mapping>") -> Scenario:
    """Validate a parsed YAML document (see the module doc) into a :class:`Scenario`."""
    r = _Reader(source)
    top = r.mapping(
        doc,
        "",
        (
            "name",
            "description",
            "map",
            "obstacles",
            "vehicles",
            "formation",
            "algorithm",
            "metrics",
            "sim",
        ),
    )
    name = r.text(r.get(top, "name", ""), "name")
    description = r.get(top, "description", "", "")
    if not isinstance(description, str):
        raise r.fail("description", description, "a string")

    mp = r.mapping(
        r.get(top, "map", ""),
        "map",
        (
            "size_cells",
            "m_per_cell",
            "origin_ned_m",
            "altitude_m",
            "safety_radius_m",
            "vehicle_radius_m",
            "sensor_range_m",
        ),
    )
    size = r.get(mp, "size_cells", "map")
    if not isinstance(size, list | tuple) or len(size) != 2:
        raise r.fail("map.size_cells", size, "a pair [x_cells, y_cells] of integers >= 2")
    nx = r.integer(size[0], "map.size_cells[0]", 2)
    ny = r.integer(size[1], "map.size_cells[1]", 2)
    m_per_cell = r.number(
        r.get(mp, "m_per_cell", "map", 1.0), "map.m_per_cell", lo=0.0, lo_open=True
    )
    origin_raw = r.get(mp, "origin_ned_m", "map", [0.0, 0.0])
    origin = r.point(origin_raw, "map.origin_ned_m")
    frame = PaperFrame(m_per_cell=m_per_cell, origin_ne_m=origin)
    grid = GridMap(n_north=ny, n_east=nx, cell_m=m_per_cell, origin_ne_m=origin)
    altitude = r.number(
        r.get(mp, "altitude_m", "map", 10.0), "map.altitude_m", lo=0.0, lo_open=True
    )
    safety = r.number(r.get(mp, "safety_radius_m", "map", 1.5), "map.safety_radius_m", lo=0.0)
    veh_radius = r.number(r.get(mp, "vehicle_radius_m", "map", 0.5), "map.vehicle_radius_m", lo=0.0)
    sensor = r.number(
        r.get(mp, "sensor_range_m", "map", math.inf),
        "map.sensor_range_m",
        lo=0.0,
        lo_open=True,
        allow_inf=True,
    )

    def to_ne(xy: tuple[float, float]) -> tuple[float, float]:
        ne = frame.to_ne(np.asarray(xy))
        return (float(ne[0]), float(ne[1]))

    obs = r.mapping(r.get(top, "obstacles", "", {}), "obstacles", ("static", "moving"))
    static: list[StaticObstacle] = []
    for j, item in enumerate(r.seq(r.get(obs, "static", "obstacles", []), "obstacles.static")):
        path = f"obstacles.static[{j}]"
        o = r.mapping(
            item, path, ("type", "centre_cells", "radius_cells", "vertices_cells", "k_repulsion")
        )
        kind = r.text(r.get(o, "type", path), f"{path}.type", ("circle", "polygon"))
        k_rep = o.get("k_repulsion")
        if k_rep is not None:
            k_rep = r.number(k_rep, f"{path}.k_repulsion", lo=0.0)
        if kind == "circle":
            for key in ("vertices_cells",):
                if key in o:
                    raise r.fail(f"{path}.{key}", o[key], "no such key for a circle")
            centre = to_ne(r.point(r.get(o, "centre_cells", path), f"{path}.centre_cells"))
            radius = r.number(
                r.get(o, "radius_cells", path), f"{path}.radius_cells", lo=0.0, lo_open=True
            )
            static.append(CircleObstacle(centre, radius * m_per_cell, k_rep))
        else:
            for key in ("centre_cells", "radius_cells"):
                if key in o:
                    raise r.fail(f"{path}.{key}", o[key], "no such key for a polygon")
            raw = r.seq(r.get(o, "vertices_cells", path), f"{path}.vertices_cells")
            verts = tuple(
                to_ne(r.point(v, f"{path}.vertices_cells[{k}]")) for k, v in enumerate(raw)
            )
            try:
                static.append(PolygonObstacle(verts, k_rep))
            except PlannerInputError as exc:
                raise r.fail(f"{path}.vertices_cells", raw, exc.expected) from None
    moving: list[MovingObstacle] = []
    for j, item in enumerate(r.seq(r.get(obs, "moving", "obstacles", []), "obstacles.moving")):
        path = f"obstacles.moving[{j}]"
        o = r.mapping(
            item,
            path,
            ("waypoints_cells", "speed_m_s", "radius_cells", "start_time_s", "loop", "k_repulsion"),
        )
        raw = r.seq(r.get(o, "waypoints_cells", path), f"{path}.waypoints_cells")
        if not raw:
            raise r.fail(f"{path}.waypoints_cells", raw, "at least one waypoint")
        wps = tuple(to_ne(r.point(v, f"{path}.waypoints_cells[{k}]")) for k, v in enumerate(raw))
        for k, wp in enumerate(wps):
            if not grid.contains(np.asarray(wp)):
                raise r.fail(f"{path}.waypoints_cells[{k}]", raw[k], "a point inside the map")
        k_rep = o.get("k_repulsion")
        if k_rep is not None:
            k_rep = r.number(k_rep, f"{path}.k_repulsion", lo=0.0)
        moving.append(
            MovingObstacle(
                waypoints_ne_m=wps,
                speed_m_s=r.number(
                    r.get(o, "speed_m_s", path), f"{path}.speed_m_s", lo=0.0, lo_open=True
                ),
                radius_m=m_per_cell
                * r.number(
                    r.get(o, "radius_cells", path), f"{path}.radius_cells", lo=0.0, lo_open=True
                ),
                start_time_s=r.number(o.get("start_time_s", 0.0), f"{path}.start_time_s"),
                loop=r.boolean(o.get("loop", False), f"{path}.loop"),
                k_repulsion=k_rep,
            )
        )
    world = World(
        grid=grid,
        static=ObstacleSet.of(static),
        moving=MovingObstacleSet(tuple(moving)),
        safety_radius_m=safety,
        vehicle_radius_m=veh_radius,
        sensor_range_m=sensor,
        altitude_m=altitude,
    )
    occupancy = world.static_occupancy()

    alg = r.mapping(r.get(top, "algorithm", "", {}), "algorithm", ("name", "params"))
    algorithm = r.text(alg.get("name", "fcdapf"), "algorithm.name", available_algorithms())
    params = _params(r, alg.get("params", {}))

    vehicles_raw = r.seq(r.get(top, "vehicles", ""), "vehicles")
    if not vehicles_raw:
        raise r.fail("vehicles", vehicles_raw, "at least one vehicle")
    vehicles: list[VehicleSpec] = []
    for i, item in enumerate(vehicles_raw):
        path = f"vehicles[{i}]"
        v = r.mapping(
            item, path, ("name", "role", "start_cells", "goal_cells", "k_att", "k_repulsion")
        )
        vname = r.text(r.get(v, "name", path), f"{path}.name")
        if any(vname == other.name for other in vehicles):
            raise r.fail(f"{path}.name", vname, "a name not used by another vehicle")
        role = r.text(r.get(v, "role", path), f"{path}.role", ROLES)
        start_xy = r.point(r.get(v, "start_cells", path), f"{path}.start_cells")
        start = to_ne(start_xy)
        _check_free(r, grid, occupancy, start, start_xy, f"{path}.start_cells")
        goal = None
        if "goal_cells" in v:
            goal_xy = r.point(v["goal_cells"], f"{path}.goal_cells")
            goal = to_ne(goal_xy)
            _check_free(r, grid, occupancy, goal, goal_xy, f"{path}.goal_cells")
        k_att = v.get("k_att")
        k_rep = v.get("k_repulsion")
        vehicles.append(
            VehicleSpec(
                name=vname,
                role=role,
                start_ne_m=start,
                goal_ne_m=goal,
                k_att=None if k_att is None else r.number(k_att, f"{path}.k_att", lo=0.0),
                k_repulsion=None
                if k_rep is None
                else r.number(k_rep, f"{path}.k_repulsion", lo=0.0),
            )
        )
    leaders = [i for i, v in enumerate(vehicles) if v.role == "leader"]
    if len(leaders) != 1:
        raise r.fail("vehicles[*].role", [v.role for v in vehicles], "exactly one 'leader'")
    leader = leaders[0]
    starts = np.array([v.start_ne_m for v in vehicles])
    min_start = 2.0 * veh_radius
    for i in range(len(vehicles)):
        for k in range(i):
            if np.linalg.norm(starts[i] - starts[k]) < min_start:
                raise r.fail(
                    f"vehicles[{i}].start_cells",
                    vehicles_raw[i].get("start_cells"),
                    f"at least {min_start} m from vehicles[{k}] (2 x vehicle_radius_m)",
                )

    formation, goals = _formation(
        r, top.get("formation", {"type": "explicit"}), vehicles, leader, frame, grid, occupancy
    )
    for i in range(len(vehicles)):
        for k in range(i):
            if np.linalg.norm(goals[i] - goals[k]) < params.min_separation_m:
                raise r.fail(
                    f"vehicles[{i}] goal",
                    goals[i].tolist(),
                    f"at least min_separation_m = {params.min_separation_m} m from the "
                    f"goal of vehicles[{k}]",
                )

    metrics = _dataclass_section(
        r,
        top.get("metrics", {}),
        "metrics",
        MetricsSpec,
        positive=("tolerance_m", "settle_speed_m_s"),
    )
    sim = _dataclass_section(
        r,
        top.get("sim", {}),
        "sim",
        SimSpec,
        positive=("dt_s", "t_max_s", "max_speed_m_s", "max_accel_m_s2", "kp_pos_1_s"),
    )
    ratio = params.planner_period_s / sim.dt_s
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise r.fail(
            "sim.dt_s",
            sim.dt_s,
            f"a divisor of algorithm.params.planner_period_s = {params.planner_period_s} s",
        )
    return Scenario(
        name=name,
        description=description,
        source=source,
        frame=frame,
        world=world,
        vehicles=tuple(vehicles),
        goals_ne_m=goals,
        leader_index=leader,
        formation=formation,
        algorithm=algorithm,
        params=params,
        metrics=metrics,
        sim=sim,
    )


def _check_free(
    r: _Reader,
    grid: GridMap,
    occupancy: np.ndarray,
    ne: tuple[float, float],
    xy: tuple[float, float],
    path: str,
) -> None:
    p = np.asarray(ne)
    if not grid.contains(p):
        size = grid.size_ne_m / grid.cell_m
        raise r.fail(
            path, list(xy), f"a point inside the map [0, {size[1]:g}] x [0, {size[0]:g}] cells"
        )
    cell = grid.cell_of(p)
    cell = np.minimum(cell, np.array(grid.shape) - 1)
    if occupancy[cell[0], cell[1]]:
        raise r.fail(
            path,
            list(xy),
            "a point outside every static obstacle inflated by "
            "map.safety_radius_m (its cell is occupied)",
        )


def _formation(
    r: _Reader,
    raw: Any,
    vehicles: list[VehicleSpec],
    leader: int,
    frame: PaperFrame,
    grid: GridMap,
    occupancy: np.ndarray,
) -> tuple[FormationSpec, np.ndarray]:
    f = r.mapping(
        raw,
        "formation",
        (
            "type",
            "spacing_cells",
            "heading_deg",
            "half_angle_deg",
            "theta1_deg",
            "theta2_deg",
            "assign",
        ),
    )
    kind = r.text(f.get("type", "explicit"), "formation.type", ("explicit", "v"))
    if kind == "explicit":
        for key in (
            "spacing_cells",
            "heading_deg",
            "half_angle_deg",
            "theta1_deg",
            "theta2_deg",
            "assign",
        ):
            if key in f:
                raise r.fail(f"formation.{key}", f[key], "no such key for type: explicit")
        goals = []
        for i, v in enumerate(vehicles):
            if v.goal_ne_m is None:
                raise r.fail(
                    f"vehicles[{i}].goal_cells",
                    "<missing>",
                    "a goal for every vehicle with formation.type: explicit",
                )
            goals.append(v.goal_ne_m)
        return FormationSpec(kind="explicit"), np.array(goals, dtype=np.float64)
    lead = vehicles[leader]
    if lead.goal_ne_m is None:
        raise r.fail(
            f"vehicles[{leader}].goal_cells", "<missing>", "the leader's goal (the tip of the V)"
        )
    spacing = frame.m_per_cell * r.number(
        r.get(f, "spacing_cells", "formation"), "formation.spacing_cells", lo=0.0, lo_open=True
    )
    if "theta1_deg" in f or "theta2_deg" in f:
        if "heading_deg" in f or "half_angle_deg" in f:
            raise r.fail(
                "formation.heading_deg",
                f.get("heading_deg"),
                "either heading_deg + half_angle_deg or theta1_deg + theta2_deg",
            )
        th1 = math.radians(r.number(r.get(f, "theta1_deg", "formation"), "formation.theta1_deg"))
        th2 = math.radians(r.number(r.get(f, "theta2_deg", "formation"), "formation.theta2_deg"))
    else:
        heading = math.radians(r.number(f.get("heading_deg", 0.0), "formation.heading_deg"))
        half = math.radians(
            r.number(
                r.get(f, "half_angle_deg", "formation"),
                "formation.half_angle_deg",
                lo=0.0,
                hi=90.0,
                lo_open=True,
            )
        )
        th1, th2 = heading + math.pi + half, heading + math.pi - half
    assign = r.text(f.get("assign", "hungarian"), "formation.assign", ("hungarian", "order"))
    n = len(vehicles)
    n_left = n // 2  # followers: ceil((n - 1) / 2) on the left, the rest on the right
    n_right = (n - 1) // 2
    slots = v_slots(np.asarray(lead.goal_ne_m), n_left, n_right, spacing, th1, th2)
    for s in range(1, n):
        if not grid.contains(slots[s]):
            raise r.fail(
                "formation",
                dict(f),
                f"every V slot inside the map (slot {s} at "
                f"{frame.from_ne(slots[s]).round(2).tolist()} cells is outside)",
            )
        cell = grid.cell_of(slots[s])
        if occupancy[cell[0], cell[1]]:
            raise r.fail(
                "formation",
                dict(f),
                f"every V slot outside the inflated obstacles "
                f"(slot {s} at {frame.from_ne(slots[s]).round(2).tolist()} cells)",
            )
    starts = np.array([v.start_ne_m for v in vehicles])
    if assign == "hungarian":
        slot_of = assign_slots(starts, slots, leader)
    else:
        order = [leader] + [i for i in range(n) if i != leader]
        # Followers in file order take L1, R1, L2, R2, ... (slot rows: 0, L1..Ln, R1..Rn).
        seq = [0] + [1 + k // 2 if k % 2 == 0 else 1 + n_left + k // 2 for k in range(n - 1)]
        slot_of = np.empty(n, dtype=np.intp)
        slot_of[order] = seq
    spec = FormationSpec(kind="v", spacing_m=spacing, theta1_rad=th1, theta2_rad=th2, assign=assign)
    return spec, slots[slot_of]


def _params(r: _Reader, raw: Any) -> PlannerParams:
    pot_names = tuple(f.name for f in fields(PotentialParams))
    plan_names = tuple(f.name for f in fields(PlannerParams) if f.name != "potential")
    m = r.mapping(raw, "algorithm.params", pot_names + plan_names)
    pot_kwargs: dict[str, Any] = {}
    plan_kwargs: dict[str, Any] = {}
    for key, value in m.items():
        path = f"algorithm.params.{key}"
        if key == "max_neighbours":
            plan_kwargs[key] = r.integer(value, path, 0)
            continue
        number = r.number(value, path, allow_inf=key == "neighbour_radius_m")
        (pot_kwargs if key in pot_names else plan_kwargs)[key] = number
    try:
        return PlannerParams(potential=PotentialParams(**pot_kwargs), **plan_kwargs)
    except PlannerInputError as exc:
        key = exc.name.split(".")[-1]
        raise r.fail(f"algorithm.params.{key}", exc.value, exc.expected) from None


def _dataclass_section(
    r: _Reader,
    raw: Any,
    path: str,
    cls: type,
    positive: tuple[str, ...],
) -> Any:
    """Read a flat section of numbers into ``cls``; ``positive`` keys must be > 0, others >= 0."""
    names = tuple(f.name for f in fields(cls))
    m = r.mapping(raw, path, names)
    kwargs = {}
    for key, value in m.items():
        if key in positive:
            kwargs[key] = r.number(value, f"{path}.{key}", lo=0.0, lo_open=True)
        else:
            kwargs[key] = r.number(value, f"{path}.{key}", lo=0.0)
    return replace(cls(), **kwargs)

"""The structure of a scenario file: one pydantic model per section, the only description of it.

Keys, types, defaults, ranges that depend on nothing else and the bounds of
:mod:`fcdapf_mav.fileformat.limits` are written here once; ``missions/schema/scenario.schema.json``
(for editors) is generated from :class:`ScenarioFile`. What depends on several values (a point
inside the map and outside the inflated obstacles, one leader, V slots, reachability, ...) is
checked while the validated file is turned into a :class:`~fcdapf_mav.planner.scenario.Scenario`
(``planner/scenario_build.py``). Positions and sizes are paper map cells (``_cells``: paper ``x``
east, ``y`` north); everything else carries its SI unit in the key name.

``metrics`` and ``sim`` are the classes the offline simulator uses (:class:`MetricsSpec`,
:class:`SimSpec`); ``algorithm.params`` takes the fields of ``PotentialParams`` and
``PlannerParams`` by their names, whose ranges those classes check themselves.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Annotated, Any, Literal

from pydantic import AllowInfNan, Discriminator, Field, Strict, Tag, create_model
from pydantic.dataclasses import dataclass as section

from fcdapf_mav.fileformat.fields import (
    SECTION_CONFIG,
    Bool,
    FileModel,
    Integer,
    Name,
    NonNegative,
    NonNegativeSize,
    Number,
    NumberOrInf,
    Pair,
    Positive,
    PositiveOrInf,
    Size,
    Text,
)
from fcdapf_mav.fileformat.limits import (
    MAX_CELL_M,
    MAX_MAP_CELLS,
    MAX_MOVING_OBSTACLES,
    MAX_POLYGON_VERTICES,
    MAX_STATIC_OBSTACLES,
    MAX_VEHICLES,
    MAX_WAYPOINTS,
)
from fcdapf_mav.formation_detector import FormationCriterion
from fcdapf_mav.planner.algorithms.contract import PlannerParams
from fcdapf_mav.planner.potential import PotentialParams

MapSide = Annotated[int, Strict(), Field(ge=2, le=MAX_MAP_CELLS)]


class MapSection(FileModel):
    """``map``: the cell grid, flight altitude and radii."""

    size_cells: Annotated[
        tuple[MapSide, MapSide],
        Strict(False),
        Field(description="[x_cells, y_cells], bounded by MAX_MAP_CELLS"),
    ]
    m_per_cell: Annotated[Positive, Field(le=MAX_CELL_M, description="metres per paper cell")] = 1.0
    origin_ned_m: Annotated[Pair, Field(description="NED (north, east) of paper (0, 0)")] = (
        0.0,
        0.0,
    )
    altitude_m: Annotated[Positive, Field(description="constant flight altitude, m")] = 10.0
    safety_radius_m: Annotated[NonNegativeSize, Field(description="obstacle inflation, m")] = 1.5
    vehicle_radius_m: NonNegativeSize = 0.5
    sensor_range_m: Annotated[
        PositiveOrInf, Field(description="m; .inf = the paper's global view")
    ] = math.inf


class CircleEntry(FileModel):
    """A static circle."""

    type: Literal["circle"]
    centre_cells: Pair
    radius_cells: Size
    k_repulsion: NonNegative | None = None


class PolygonEntry(FileModel):
    """A static convex polygon."""

    type: Literal["polygon"]
    vertices_cells: Annotated[
        list[Pair],
        Field(
            min_length=3,
            max_length=MAX_POLYGON_VERTICES,
            description="[x, y] corners of a convex polygon, bounded by MAX_POLYGON_VERTICES",
        ),
    ]
    k_repulsion: NonNegative | None = None


class MovingEntry(FileModel):
    """A moving obstacle flying through its waypoints at constant speed."""

    waypoints_cells: Annotated[
        list[Pair],
        Field(min_length=1, max_length=MAX_WAYPOINTS, description="bounded by MAX_WAYPOINTS"),
    ]
    speed_m_s: Positive
    radius_cells: Size
    start_time_s: Number = 0.0
    loop: Bool = False
    k_repulsion: NonNegative | None = None


class ObstaclesSection(FileModel):
    """``obstacles``: static circles and polygons, moving obstacles."""

    static: Annotated[
        list[Annotated[CircleEntry | PolygonEntry, Field(discriminator="type")]],
        Field(max_length=MAX_STATIC_OBSTACLES, description="bounded by MAX_STATIC_OBSTACLES"),
    ] = Field(default_factory=list)
    moving: Annotated[
        list[MovingEntry],
        Field(max_length=MAX_MOVING_OBSTACLES, description="bounded by MAX_MOVING_OBSTACLES"),
    ] = Field(default_factory=list)


class VehicleEntry(FileModel):
    """One vehicle: its role, start and (explicit formation, or the V's leader) goal."""

    name: Name
    role: Literal["leader", "follower"]
    start_cells: Pair
    goal_cells: Pair | None = None
    k_att: NonNegative | None = None
    k_repulsion: NonNegative | None = None


class ExplicitFormation(FileModel):
    """``formation: {type: explicit}``: the goals are the vehicles' ``goal_cells``."""

    type: Literal["explicit"] = "explicit"


HalfAngle = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0, le=90)]


class VFormation(FileModel):
    """``formation: {type: v}``: slots behind the leader's goal (eqs 13-16)."""

    type: Literal["v"]
    spacing_cells: Size
    heading_deg: Annotated[Number | None, Field(description="with half_angle_deg")] = None
    half_angle_deg: HalfAngle | None = None
    theta1_deg: Annotated[Number | None, Field(description="with theta2_deg")] = None
    theta2_deg: Annotated[Number | None, Field(description="with theta1_deg")] = None
    assign: Literal["hungarian", "order"] = "hungarian"


def _formation_type(value: Any) -> str | None:
    """The formation's tag: its ``type`` key, ``explicit`` when absent."""
    if isinstance(value, dict):
        return value.get("type", "explicit")
    return getattr(value, "type", None)


Formation = Annotated[
    Annotated[ExplicitFormation, Tag("explicit")] | Annotated[VFormation, Tag("v")],
    Discriminator(_formation_type),
]


def _params_section() -> type[FileModel]:
    """``algorithm.params``: every field of ``PotentialParams`` and ``PlannerParams`` by name,
    optional; the classes check the ranges when they are built."""
    fields: dict[str, Any] = {}
    for cls in (PotentialParams, PlannerParams):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name == "potential":
                continue
            default = f.default if f.default is not dataclasses.MISSING else None
            tp = Integer if hints[f.name] is int else NumberOrInf
            note = f"{cls.__name__}.{f.name}, default {default}"
            fields[f.name] = (tp | None, Field(default=None, description=note))
    return create_model("AlgorithmParams", __base__=FileModel, **fields)


AlgorithmParams = _params_section()


class AlgorithmSection(FileModel):
    """``algorithm``: which planner (registry name) and its constants."""

    name: Annotated[
        Name, Field(description="a registered algorithm: fcd, fcdapf, fcdapf_geo, ...")
    ] = "fcdapf"
    params: AlgorithmParams = AlgorithmParams()  # type: ignore[valid-type]


@section(frozen=True, config=SECTION_CONFIG)
class MetricsSpec:
    """When the formation counts as reached."""

    tolerance_m: Positive = 1.0
    """Every vehicle within this distance of its slot (m)."""
    settle_speed_m_s: Positive = 0.3
    """... and slower than this (m/s) ..."""
    dwell_s: NonNegative = 1.0
    """... for at least this long (s)."""

    @property
    def criterion(self) -> FormationCriterion:
        """This section as the criterion of ``fcdapf_mav.formation_detector``."""
        return FormationCriterion(self.tolerance_m, self.settle_speed_m_s, self.dwell_s)


@section(frozen=True, config=SECTION_CONFIG)
class SimSpec:
    """Offline simulator settings (kinematic point-mass vehicles)."""

    dt_s: Positive = 0.02
    """Integration step (s); the planner period must be a multiple of it."""
    t_max_s: Positive = 150.0
    """Give up after this long (s)."""
    max_speed_m_s: Positive = 12.0
    """Vehicle speed limit (m/s)."""
    max_accel_m_s2: Positive = 3.0
    """Vehicle horizontal acceleration limit (m/s^2)."""
    kp_pos_1_s: Positive = 1.5
    """Position-error gain of the vehicles' velocity command (1/s)."""
    stop_hold_s: NonNegative = 3.0
    """Stop once formed for this long and no obstacle moves any more (s)."""
    stall_stop_s: PositiveOrInf = math.inf
    """Stop as ``stalled`` once no vehicle has moved (all below 0.05 m/s) for this long, unformed,
    with no obstacle moving (s); ``inf`` = never. The sweep uses it: a planner whose output
    depends only on positions cannot leave such a state, so flying on to ``t_max_s`` is waste."""


class ScenarioFile(FileModel):
    """A scenario file (``missions/exp*.yaml``, or a mission's ``scenario`` mapping)."""

    name: Name
    description: Text = ""
    map: MapSection
    obstacles: ObstaclesSection = ObstaclesSection()
    vehicles: Annotated[
        list[VehicleEntry],
        Field(min_length=1, max_length=MAX_VEHICLES, description="bounded by MAX_VEHICLES"),
    ]
    formation: Formation = ExplicitFormation()
    algorithm: AlgorithmSection = AlgorithmSection()
    metrics: MetricsSpec = MetricsSpec()
    sim: SimSpec = SimSpec()

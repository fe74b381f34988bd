"""What an export may know beyond the log itself: names, goals, map, obstacles, tolerances.

The ground station fills it from the mission file (``fcdapf_mav.gcs.mission``); a bare ``.tlog``
from SITL exports with the defaults (vehicles named ``sys<N>``, no goals, map from the data).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from fcdapf_mav.geo import GeoPoint

PLANNING_START_TEXT = "fcdapf: planning start"
"""STATUSTEXT the ground station sends to every vehicle when the planning loop takes over."""
PLANNING_END_TEXT = "fcdapf: planning end"
"""STATUSTEXT the ground station sends when the planning loop stops (formation held or abort)."""


@dataclass(frozen=True)
class ObstacleOutline:
    """A static obstacle's outline in the map frame, for the plot: vertices ``(north_m, east_m)``
    in order (a disc comes as a many-sided polygon). The planner's obstacles
    (``fcdapf_mav.planner.obstacles``) are the shapes the flight used; the export only draws."""

    vertices_ne_m: tuple[tuple[float, float], ...]

    @classmethod
    def disc(
        cls, centre_ne_m: tuple[float, float], radius_m: float, sides: int = 72
    ) -> ObstacleOutline:
        """The outline of a disc of ``radius_m`` (m) around ``centre_ne_m``."""
        n0, e0 = centre_ne_m
        return cls(
            tuple(
                (
                    n0 + radius_m * math.cos(2.0 * math.pi * k / sides),
                    e0 + radius_m * math.sin(2.0 * math.pi * k / sides),
                )
                for k in range(sides)
            )
        )


@dataclass(frozen=True)
class ExportContext:
    """Mission knowledge used by the export. All positions are map-frame NED metres.

    Attributes:
        names: vehicle name per MAVLink system id.
        goals_ne_m: formation slot (north, east) per system id, for time to formation.
        tolerance_m: horizontal distance to the slot that counts as "in formation" (m).
        settle_speed_m_s: ... with every vehicle slower than this (m/s) ...
        dwell_s: ... for at least this long (s): the offline simulator's criterion.
        safety_distance_m: minimum allowed distance between two vehicles (m).
        home: geographic position of the map-frame origin, if known.
        map_ne_m: ``(north_min, north_max, east_min, east_max)`` of the map (m), if known.
        obstacles: outlines of the static obstacles, drawn on the plot.
        mission_name: the mission's name, the title of the plot ("" for a bare log).
    """

    names: dict[int, str] = field(default_factory=dict)
    goals_ne_m: dict[int, tuple[float, float]] = field(default_factory=dict)
    tolerance_m: float = 1.0
    settle_speed_m_s: float = math.inf
    dwell_s: float = 0.0
    safety_distance_m: float | None = None
    home: GeoPoint | None = None
    map_ne_m: tuple[float, float, float, float] | None = None
    obstacles: tuple[ObstacleOutline, ...] = ()
    mission_name: str = ""

    def name_of(self, sysid: int) -> str:
        """The vehicle's name, or ``sys<id>`` when the mission does not name it."""
        return self.names.get(sysid, f"sys{sysid}")

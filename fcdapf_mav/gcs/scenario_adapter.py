"""Where the running ground station meets the planner library (the mission's scenario is loaded
and checked by ``gcs/mission.py`` through the planner's own loader):

* :func:`make_planner` - the scenario's algorithm, wrapped as :class:`GcsPlanner`;
* :func:`make_guard` - the final setpoint check (map box, altitude band, static obstacles);
* :func:`export_context` - names, slots, map and tolerances for the log export.

The planner's ``tick`` takes the moving obstacles it has *observed* in ``world.moving`` order;
the ground station observes them only as ADSB_VEHICLE traffic, whose ICAO address is
``ADSB_ICAO_BASE + j`` for moving obstacle ``j`` (the emulator's convention).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

ADSB_ICAO_BASE = 0xFCD000
"""ICAO address of moving obstacle 0 as published by the emulator (j-th: base + j)."""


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
    algo = sc.make_planner()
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
    from fcdapf_mav.logs.context import ExportContext, ObstacleOutline
    from fcdapf_mav.planner.obstacles import CircleObstacle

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
    outlines = tuple(
        ObstacleOutline.disc(
            (float(ob.centre_ne_m[0]), float(ob.centre_ne_m[1])), float(ob.radius_m)
        )
        if isinstance(ob, CircleObstacle)
        else ObstacleOutline(tuple((float(n), float(e)) for n, e in ob.vertices_ne_m))
        for ob in w.static.obstacles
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
        obstacles=outlines,
        mission_name=mission.name,
    )

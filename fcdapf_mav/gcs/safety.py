"""The final check on every setpoint at the link edge: inside the geofence, outside obstacles.

The planner should never produce such a setpoint; this check makes sure a planner bug, a frame
mix-up or a stale map never reaches a vehicle. All positions are map-frame NED metres.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from fcdapf_mav.logs.context import CircleObstacle


@dataclass(frozen=True)
class Geofence:
    """Box in the map frame: north/east bounds (m) and altitude band above home (m)."""

    north_min_m: float
    north_max_m: float
    east_min_m: float
    east_max_m: float
    alt_min_m: float = -1.0
    alt_max_m: float = 120.0

    def violation(self, pos_ned_m: np.ndarray) -> str:
        """'' if inside, else what is wrong."""
        n, e, d = (float(v) for v in pos_ned_m)
        if not (self.north_min_m <= n <= self.north_max_m):
            return f"north {n:.2f} m outside [{self.north_min_m:g}, {self.north_max_m:g}]"
        if not (self.east_min_m <= e <= self.east_max_m):
            return f"east {e:.2f} m outside [{self.east_min_m:g}, {self.east_max_m:g}]"
        if not (self.alt_min_m <= -d <= self.alt_max_m):
            return f"altitude {-d:.2f} m outside [{self.alt_min_m:g}, {self.alt_max_m:g}]"
        return ""


@dataclass(frozen=True)
class SetpointGuard:
    """Geofence plus static obstacles inflated by ``margin_m``.

    ``signed_distance`` (e.g. the planner's ``ObstacleSet.signed_distance``) maps a point
    ``(2,)`` north/east (m) to its signed distances ``(M,)`` (m) from every obstacle surface;
    ``obstacles`` are plain circles for callers without the planner.
    """

    fence: Geofence | None = None
    obstacles: Sequence[CircleObstacle] = field(default_factory=tuple)
    margin_m: float = 0.0
    signed_distance: Callable[[np.ndarray], np.ndarray] | None = None

    def check(self, pos_ned_m: np.ndarray) -> str:
        """'' if the position may be sent, else the reason it may not."""
        p = np.asarray(pos_ned_m, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return f"position {p.tolist()} is not 3 finite numbers"
        if self.fence is not None:
            why = self.fence.violation(p)
            if why:
                return f"outside the geofence ({why})"
        if self.signed_distance is not None:
            d = np.asarray(self.signed_distance(p[:2]), dtype=np.float64).reshape(-1)
            if d.size and float(d.min()) < self.margin_m:
                j = int(np.argmin(d))
                return (
                    f"inside known obstacle {j} (distance to its surface {d[j]:.2f} m < "
                    f"margin {self.margin_m:g} m)"
                )
        for ob in self.obstacles:
            d = float(np.hypot(p[0] - ob.north_m, p[1] - ob.east_m))
            if d < ob.radius_m + self.margin_m:
                return (
                    f"inside obstacle at N{ob.north_m:g} E{ob.east_m:g} "
                    f"(distance {d:.2f} m < radius {ob.radius_m:g} + margin {self.margin_m:g} m)"
                )
        return ""

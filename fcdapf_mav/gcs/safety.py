"""The final check on every setpoint at the link edge: inside the geofence, outside obstacles.

The planner should never produce such a setpoint; this check makes sure a planner bug, a frame
mix-up or a stale map never reaches a vehicle. All positions are map-frame NED metres.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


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
        return self.violation_at(n, e, d)

    def violation_at(self, n: float, e: float, d: float) -> str:
        """:meth:`violation` of the point (``n``, ``e``, ``d``) m."""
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

    ``signed_distance`` (the planner's ``ObstacleSet.signed_distance``) maps a point ``(2,)``
    north/east (m) to its signed distances ``(M,)`` (m) from every obstacle surface.
    """

    fence: Geofence | None = None
    margin_m: float = 0.0
    signed_distance: Callable[[np.ndarray], np.ndarray] | None = None

    def check(self, pos_ned_m: np.ndarray) -> str:
        """'' if the position may be sent, else the reason it may not."""
        p = np.asarray(pos_ned_m, dtype=np.float64)
        if p.shape != (3,):
            return f"position {p.tolist()} is not 3 finite numbers"
        # math on three floats, not NumPy: every setpoint of every vehicle passes here
        n, e, d = p.tolist()
        if not (math.isfinite(n) and math.isfinite(e) and math.isfinite(d)):
            return f"position {p.tolist()} is not 3 finite numbers"
        if self.fence is not None:
            why = self.fence.violation_at(n, e, d)
            if why:
                return f"outside the geofence ({why})"
        if self.signed_distance is not None:
            dist = np.asarray(self.signed_distance(p[:2]), dtype=np.float64).reshape(-1)
            j = int(np.argmin(dist)) if dist.size else -1
            if j >= 0 and dist[j] < self.margin_m:
                return (
                    f"inside known obstacle {j} (distance to its surface {dist[j]:.2f} m < "
                    f"margin {self.margin_m:g} m)"
                )
        return ""

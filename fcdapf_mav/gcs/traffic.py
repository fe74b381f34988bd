"""Other traffic as the ground station knows it: ADSB_VEHICLE reports turned into map-frame tracks.

Reports arrive a few times a second (the emulator: 4 Hz; a real ADS-B receiver: about 1-2 Hz per
target) while the planner ticks at 20 Hz and estimates each moving obstacle's velocity from
successive positions. Handing it the last report unchanged would make an obstacle jump every
quarter second and stand still in between, so each track is dead-reckoned to the planning time
with the velocity of a least-squares line through its recent reports. A target not heard for
``stale_s`` is held at its last known position (never extrapolated further).

Positions are map-frame NED metres (converted from geodetic about the mission's ``home``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from fcdapf_mav.geo import GeoPoint, geo_to_ned


@dataclass
class Track:
    """Recent reports of one target: vehicle times (s) and map NED positions (m)."""

    icao: int
    t_s: deque[float] = field(default_factory=lambda: deque(maxlen=8))
    pos_ned_m: deque[np.ndarray] = field(default_factory=lambda: deque(maxlen=8))

    @property
    def last_t_s(self) -> float:
        """Time of the latest report (s)."""
        return self.t_s[-1]

    def velocity_ned_m_s(self, window_s: float) -> np.ndarray:
        """Least-squares velocity (3,) over the reports of the last ``window_s`` seconds."""
        t = np.array(self.t_s)
        keep = t >= t[-1] - window_s
        if keep.sum() < 2:
            return np.zeros(3)
        t = t[keep]
        p = np.array(self.pos_ned_m)[keep]
        tc = t - t.mean()
        den = float(tc @ tc)
        if den <= 1e-12:
            return np.zeros(3)
        return (tc @ (p - p.mean(axis=0))) / den


class TrafficTracker:
    """Tracks of the targets heard on any link. Not thread-safe: the planning loop owns it."""

    def __init__(self, home: GeoPoint, window_s: float = 1.0, stale_s: float = 2.0) -> None:
        self.home = home
        self.window_s = window_s
        self.stale_s = stale_s
        self.tracks: dict[int, Track] = {}

    def update(self, reports: dict[int, tuple[float, float, float, float]]) -> None:
        """Add reports ``ICAO -> (t_s, lat deg, lon deg, alt m AMSL)`` newer than the track's."""
        for icao, (t, lat, lon, alt) in reports.items():
            tr = self.tracks.get(icao)
            if tr is None:
                tr = self.tracks[icao] = Track(icao)
            elif t <= tr.last_t_s:
                continue
            tr.t_s.append(float(t))
            tr.pos_ned_m.append(geo_to_ned(self.home, lat, lon, alt))

    def positions(self, now_s: float) -> dict[int, np.ndarray]:
        """ICAO -> map NED position (3,) (m) at ``now_s``, dead-reckoned (see module doc)."""
        out = {}
        for icao, tr in self.tracks.items():
            age = now_s - tr.last_t_s
            p = tr.pos_ned_m[-1]
            if 0.0 < age <= self.stale_s:
                p = p + tr.velocity_ned_m_s(self.window_s) * age
            out[icao] = np.asarray(p, dtype=np.float64)
        return out


def merge_reports(
    per_link: list[dict[int, tuple[float, float, float, float]]],
) -> dict[int, tuple[float, float, float, float]]:
    """The newest report of each target over every link."""
    seen: dict[int, tuple[float, float, float, float]] = {}
    for reports in per_link:
        for icao, rec in reports.items():
            if icao not in seen or rec[0] > seen[icao][0]:
                seen[icao] = rec
    return seen


__all__ = ["Track", "TrafficTracker", "merge_reports"]

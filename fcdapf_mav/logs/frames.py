"""Geographic <-> local NED conversion and the alignment of each vehicle's local frame to the map.

Everything internal is local NED in metres in the *map frame* (the frame the planner and the
emulator share). A real autopilot reports ``LOCAL_POSITION_NED`` relative to its own EKF origin,
which for several PX4 or ArduPilot SITL instances is a different point per vehicle; its
``GLOBAL_POSITION_INT`` is absolute. The offset of a vehicle's local frame in the map frame is
therefore estimated from pairs of (global, local) samples taken at rest.

Projection: azimuthal equidistant, exactly PX4's ``map_projection_project`` / ``reproject``
(``lib/geo``), Earth radius 6 371 000 m; on a 1 km map it agrees with a flat-earth conversion to
well under a millimetre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EARTH_RADIUS_M = 6_371_000.0
"""Mean Earth radius used by PX4's local projection (m)."""


@dataclass(frozen=True)
class GeoPoint:
    """A geographic position: WGS-84 latitude/longitude (deg) and altitude AMSL (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat_deg <= 90.0):
            raise ValueError(f"latitude must be within [-90, 90] deg, got {self.lat_deg}")
        if not (-180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"longitude must be within [-180, 180] deg, got {self.lon_deg}")


def geo_to_ned(
    ref: GeoPoint,
    lat_deg: np.ndarray | float,
    lon_deg: np.ndarray | float,
    alt_m: np.ndarray | float | None = None,
) -> np.ndarray:
    """Project latitude/longitude (deg) and altitude AMSL (m) to NED (m) around ``ref``.

    Returns shape ``(..., 3)``; down is ``ref.alt_m - alt_m`` (0 where ``alt_m`` is None).
    """
    lat = np.radians(np.asarray(lat_deg, dtype=np.float64))
    lon = np.radians(np.asarray(lon_deg, dtype=np.float64))
    lat0 = math.radians(ref.lat_deg)
    lon0 = math.radians(ref.lon_deg)
    sin_lat, cos_lat = np.sin(lat), np.cos(lat)
    cos_d_lon = np.cos(lon - lon0)
    arg = np.clip(math.sin(lat0) * sin_lat + math.cos(lat0) * cos_lat * cos_d_lon, -1.0, 1.0)
    c = np.arccos(arg)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(np.abs(c) > 1e-12, c / np.sin(c), 1.0)
    north = k * (math.cos(lat0) * sin_lat - math.sin(lat0) * cos_lat * cos_d_lon) * EARTH_RADIUS_M
    east = k * cos_lat * np.sin(lon - lon0) * EARTH_RADIUS_M
    down = np.zeros_like(north) if alt_m is None else ref.alt_m - np.asarray(alt_m, np.float64)
    return np.stack(np.broadcast_arrays(north, east, down), axis=-1)


def ned_to_geo(ref: GeoPoint, ned_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`geo_to_ned`: NED (m), shape ``(..., 3)`` -> (lat deg, lon deg, alt m)."""
    ned = np.asarray(ned_m, dtype=np.float64)
    x = ned[..., 0] / EARTH_RADIUS_M
    y = ned[..., 1] / EARTH_RADIUS_M
    lat0 = math.radians(ref.lat_deg)
    lon0 = math.radians(ref.lon_deg)
    c = np.hypot(x, y)
    sin_c, cos_c = np.sin(c), np.cos(c)
    with np.errstate(invalid="ignore", divide="ignore"):
        lat = np.where(
            c > 1e-12,
            np.arcsin(cos_c * math.sin(lat0) + x * sin_c * math.cos(lat0) / np.where(c > 0, c, 1)),
            lat0,
        )
        lon = np.where(
            c > 1e-12,
            lon0 + np.arctan2(y * sin_c, c * math.cos(lat0) * cos_c - x * math.sin(lat0) * sin_c),
            lon0,
        )
    return np.degrees(lat), np.degrees(lon), ref.alt_m - ned[..., 2]


def estimate_local_origin(
    ref: GeoPoint,
    global_lat_deg: np.ndarray,
    global_lon_deg: np.ndarray,
    local_ne_m: np.ndarray,
    speed_m_s: np.ndarray | None = None,
    at_rest_m_s: float = 0.2,
) -> np.ndarray:
    """Horizontal position (N, E) in metres of a vehicle's local-frame origin around ``ref``.

    Args:
        ref: geographic reference of the map frame.
        global_lat_deg, global_lon_deg: (K,) samples of GLOBAL_POSITION_INT.
        local_ne_m: (K, 2) LOCAL_POSITION_NED north/east at the same instants (nearest samples).
        speed_m_s: (K,) ground speed; only samples slower than ``at_rest_m_s`` are used when
            there are any, since time skew between the two messages matters only when moving.

    Returns:
        (2,) median of ``project(global) - local``.
    """
    lat = np.asarray(global_lat_deg, np.float64)
    if lat.size == 0:
        raise ValueError("need at least one (global, local) pair to align a local frame")
    ne = geo_to_ned(ref, lat, global_lon_deg)[..., :2]
    diff = ne - np.asarray(local_ne_m, np.float64)
    if speed_m_s is not None:
        rest = np.asarray(speed_m_s) < at_rest_m_s
        if rest.any():
            diff = diff[rest]
    return np.median(diff, axis=0)

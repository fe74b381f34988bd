"""Geodetic <-> local NED conversion: the one implementation of PX4's ``map_projection``.

PX4's ``map_projection_project`` / ``map_projection_reproject`` (``lib/geo``): an azimuthal
equidistant projection on a sphere of radius ``EARTH_RADIUS_M`` around a reference point. Exact
at the reference, well below GPS noise within a few kilometres (on a 1 km map it agrees with a
flat-earth conversion to well under a millimetre). Altitudes are metres above mean sea level
(AMSL); local ``down`` is measured from the reference altitude.

Two forms of the same formulas:

* :func:`geo_to_ned` / :func:`ned_to_geo`: numpy-vectorised, the reference (logs, ground station);
* :func:`geodetic_to_ned` / :func:`ned_to_geodetic`: scalar ``math``, for the emulator's
  telemetry hot path, where numpy's per-call overhead dominates. ``tests/test_geo.py`` holds the
  two to 1e-9 m / 1e-12 deg of each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EARTH_RADIUS_M = 6_371_000.0
"""PX4's CONSTANTS_RADIUS_OF_EARTH (m)."""

MIN_ALT_M = -1000.0
"""Lowest altitude AMSL (m) a :class:`GeoPoint` accepts."""
MAX_ALT_M = 10000.0
"""Highest altitude AMSL (m) a :class:`GeoPoint` accepts."""

_C_EPS = 1e-12
"""Angular distance (rad) below which ``c / sin(c)`` is taken as exactly 1."""


@dataclass(frozen=True)
class GeoPoint:
    """A geodetic position: latitude and longitude in degrees (WGS-84), altitude in m AMSL.

    Raises ``ValueError`` unless all three are finite, the latitude is in (-90, 90) (the
    projection is singular at the poles), the longitude in [-180, 180] and the altitude in
    [``MIN_ALT_M``, ``MAX_ALT_M``].
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 < self.lat_deg < 90.0):
            raise ValueError(f"lat_deg = {self.lat_deg!r}: expected a latitude in (-90, 90)")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"lon_deg = {self.lon_deg!r}: expected a longitude in [-180, 180]")
        if not (math.isfinite(self.alt_m) and MIN_ALT_M <= self.alt_m <= MAX_ALT_M):
            raise ValueError(
                f"alt_m = {self.alt_m!r}: expected an altitude in [{MIN_ALT_M:g}, {MAX_ALT_M:g}] m"
            )


# --- vectorised (reference) ------------------------------------------------------------------


def geo_to_ned(
    ref: GeoPoint,
    lat_deg: np.ndarray | float,
    lon_deg: np.ndarray | float,
    alt_m: np.ndarray | float | None = None,
) -> np.ndarray:
    """Project latitude/longitude (deg) and altitude AMSL (m) to NED (m) around ``ref``.

    PX4 ``map_projection_project``. Returns shape ``(..., 3)``; down is ``ref.alt_m - alt_m``
    (0 where ``alt_m`` is None).
    """
    lat = np.radians(np.asarray(lat_deg, dtype=np.float64))
    lon = np.radians(np.asarray(lon_deg, dtype=np.float64))
    lat0 = math.radians(ref.lat_deg)
    lon0 = math.radians(ref.lon_deg)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    sin_lat, cos_lat = np.sin(lat), np.cos(lat)
    d_lon = lon - lon0
    cos_d_lon = np.cos(d_lon)
    arg = np.clip(sin_lat0 * sin_lat + cos_lat0 * cos_lat * cos_d_lon, -1.0, 1.0)
    c = np.arccos(arg)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(np.abs(c) < _C_EPS, 1.0, c / np.sin(c))
    north = k * (cos_lat0 * sin_lat - sin_lat0 * cos_lat * cos_d_lon) * EARTH_RADIUS_M
    east = k * cos_lat * np.sin(d_lon) * EARTH_RADIUS_M
    down = np.zeros_like(north) if alt_m is None else ref.alt_m - np.asarray(alt_m, np.float64)
    return np.stack(np.broadcast_arrays(north, east, down), axis=-1)


def ned_to_geo(ref: GeoPoint, ned_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`geo_to_ned`: NED (m), shape ``(..., 3)`` -> (lat deg, lon deg, alt m).

    PX4 ``map_projection_reproject``; the altitude is AMSL.
    """
    ned = np.asarray(ned_m, dtype=np.float64)
    x = ned[..., 0] / EARTH_RADIUS_M
    y = ned[..., 1] / EARTH_RADIUS_M
    lat0 = math.radians(ref.lat_deg)
    lon0 = math.radians(ref.lon_deg)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    c = np.hypot(x, y)
    sin_c, cos_c = np.sin(c), np.cos(c)
    moved = c > 0.0
    c_safe = np.where(moved, c, 1.0)
    with np.errstate(invalid="ignore"):
        lat = np.arcsin(cos_c * sin_lat0 + (x * sin_c * cos_lat0) / c_safe)
    lon = lon0 + np.arctan2(y * sin_c, c * cos_lat0 * cos_c - x * sin_lat0 * sin_c)
    # exactly the reference at the reference (no degrees(radians(.)) round-off)
    lat_deg = np.where(moved, np.degrees(lat), ref.lat_deg)
    lon_deg = np.where(moved, np.degrees(lon), ref.lon_deg)
    return lat_deg, lon_deg, ref.alt_m - ned[..., 2]


# --- scalar (emulator hot path) ----------------------------------------------------------------


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, alt_m: float, ref: GeoPoint
) -> tuple[float, float, float]:
    """Local (north_m, east_m, down_m) of a geodetic point relative to ``ref``.

    Scalar :func:`geo_to_ned` (PX4 ``map_projection_project``); ``alt_m`` is AMSL.
    """
    lat = math.radians(lat_deg)
    lat0 = math.radians(ref.lat_deg)
    d_lon = math.radians(lon_deg) - math.radians(ref.lon_deg)
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    cos_d_lon = math.cos(d_lon)
    arg = max(-1.0, min(1.0, sin_lat0 * sin_lat + cos_lat0 * cos_lat * cos_d_lon))
    c = math.acos(arg)
    k = 1.0 if abs(c) < _C_EPS else c / math.sin(c)
    north = k * (cos_lat0 * sin_lat - sin_lat0 * cos_lat * cos_d_lon) * EARTH_RADIUS_M
    east = k * cos_lat * math.sin(d_lon) * EARTH_RADIUS_M
    return north, east, ref.alt_m - alt_m


def ned_to_geodetic(
    north_m: float, east_m: float, down_m: float, ref: GeoPoint
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of the local point ``(north_m, east_m, down_m)`` from ``ref``.

    Scalar :func:`ned_to_geo` (PX4 ``map_projection_reproject``).
    """
    return ned_to_geodetic_deg(north_m, east_m, down_m, ref.lat_deg, ref.lon_deg, ref.alt_m)


def ned_to_geodetic_deg(
    north_m: float, east_m: float, down_m: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """:func:`ned_to_geodetic` with the reference as numbers: plain ``math``, so that numba
    compiles this same source into the emulator's telemetry kernel
    (``fcdapf_mav.emulator.wire_kernel``)."""
    x = north_m / EARTH_RADIUS_M
    y = east_m / EARTH_RADIUS_M
    c = math.hypot(x, y)
    if c == 0.0:
        return lat0_deg, lon0_deg, alt0_m - down_m
    lat0 = math.radians(lat0_deg)
    sin_c, cos_c = math.sin(c), math.cos(c)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    lat = math.asin(cos_c * sin_lat0 + (x * sin_c * cos_lat0) / c)
    lon = math.radians(lon0_deg) + math.atan2(
        y * sin_c, c * cos_lat0 * cos_c - x * sin_lat0 * sin_c
    )
    return math.degrees(lat), math.degrees(lon), alt0_m - down_m


__all__ = [
    "EARTH_RADIUS_M",
    "MAX_ALT_M",
    "MIN_ALT_M",
    "GeoPoint",
    "geo_to_ned",
    "geodetic_to_ned",
    "ned_to_geo",
    "ned_to_geodetic",
    "ned_to_geodetic_deg",
]

"""Local tangent plane <-> geodetic conversion: the one place the emulator leaves local NED.

PX4's ``map_projection`` (``lib/geo``): an azimuthal equidistant projection on a sphere of radius
``EARTH_RADIUS_M`` around a reference point. Exact at the reference, well below GPS noise within a
few kilometres, which is the emulator's range. Altitudes are metres above mean sea level (AMSL);
local ``down`` is measured from the reference altitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6371000.0
"""PX4's CONSTANTS_RADIUS_OF_EARTH (m)."""


@dataclass(frozen=True)
class GeoPoint:
    """A geodetic position: latitude and longitude in degrees (WGS-84), altitude in m AMSL."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 < self.lat_deg < 90.0):
            raise ValueError(f"lat_deg = {self.lat_deg!r}: expected a latitude in (-90, 90)")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"lon_deg = {self.lon_deg!r}: expected a longitude in [-180, 180]")
        if not (math.isfinite(self.alt_m) and -1000.0 <= self.alt_m <= 10000.0):
            raise ValueError(f"alt_m = {self.alt_m!r}: expected an altitude in [-1000, 10000] m")


def ned_to_geodetic(
    north_m: float, east_m: float, down_m: float, ref: GeoPoint
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of the local point ``(north_m, east_m, down_m)`` from ``ref``.

    PX4 ``map_projection_reproject``.
    """
    x = north_m / EARTH_RADIUS_M
    y = east_m / EARTH_RADIUS_M
    c = math.hypot(x, y)
    lat0 = math.radians(ref.lat_deg)
    lon0 = math.radians(ref.lon_deg)
    if c == 0.0:
        return ref.lat_deg, ref.lon_deg, ref.alt_m - down_m
    sin_c, cos_c = math.sin(c), math.cos(c)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    lat = math.asin(cos_c * sin_lat0 + (x * sin_c * cos_lat0) / c)
    lon = lon0 + math.atan2(y * sin_c, c * cos_lat0 * cos_c - x * sin_lat0 * sin_c)
    return math.degrees(lat), math.degrees(lon), ref.alt_m - down_m


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, alt_m: float, ref: GeoPoint
) -> tuple[float, float, float]:
    """Local (north_m, east_m, down_m) of a geodetic point relative to ``ref``.

    PX4 ``map_projection_project``; ``alt_m`` is AMSL.
    """
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    lat0 = math.radians(ref.lat_deg)
    lon0 = math.radians(ref.lon_deg)
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    cos_d_lon = math.cos(lon - lon0)
    arg = max(-1.0, min(1.0, sin_lat0 * sin_lat + cos_lat0 * cos_lat * cos_d_lon))
    c = math.acos(arg)
    k = 1.0 if abs(c) < 1e-12 else c / math.sin(c)
    north = k * (cos_lat0 * sin_lat - sin_lat0 * cos_lat * cos_d_lon) * EARTH_RADIUS_M
    east = k * cos_lat * math.sin(lon - lon0) * EARTH_RADIUS_M
    return north, east, ref.alt_m - alt_m


__all__ = ["EARTH_RADIUS_M", "GeoPoint", "geodetic_to_ned", "ned_to_geodetic"]

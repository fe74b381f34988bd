"""fcdapf_mav.geo: one GeoPoint, and the scalar projection agreeing with the vectorised one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav import geo
from fcdapf_mav.geo import (
    EARTH_RADIUS_M,
    GeoPoint,
    geo_to_ned,
    geodetic_to_ned,
    ned_to_geo,
    ned_to_geodetic,
)

HOME = GeoPoint(47.397742, 8.545594, 488.0)
REFS = [
    HOME,
    GeoPoint(0.0, 0.0, 0.0),
    GeoPoint(-33.8688, 151.2093, 58.0),
    GeoPoint(78.2232, 15.6267, 10.0),  # high latitude
    GeoPoint(-64.5, -179.999, -50.0),  # next to the antimeridian
    GeoPoint(35.0, 180.0, 9000.0),
]
RANGE_M = 5000.0
TOL_M = 1e-9
TOL_DEG = 1e-12


def _random_ned(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` points uniformly within ``RANGE_M`` horizontally, plus a few degenerate ones."""
    r = RANGE_M * np.sqrt(rng.uniform(0.0, 1.0, n))
    a = rng.uniform(-math.pi, math.pi, n)
    ned = np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(-500.0, 500.0, n)])
    tiny = np.array(
        [[0.0, 0.0, 0.0], [1e-9, 0.0, 0.0], [0.0, -1e-9, 1.0], [1e-6, 1e-6, 0.0], [RANGE_M, 0, 0]]
    )
    return np.vstack([ned, tiny])


@pytest.mark.parametrize("ref", REFS, ids=lambda r: f"{r.lat_deg:g},{r.lon_deg:g}")
def test_scalar_agrees_with_vectorised(ref: GeoPoint) -> None:
    rng = np.random.default_rng(12345)
    ned = _random_ned(rng, 1000)
    lat_v, lon_v, alt_v = ned_to_geo(ref, ned)
    for i, (n, e, d) in enumerate(ned):
        lat_s, lon_s, alt_s = ned_to_geodetic(float(n), float(e), float(d), ref)
        assert abs(lat_s - lat_v[i]) <= TOL_DEG, (n, e)
        assert abs(lon_s - lon_v[i]) <= TOL_DEG, (n, e)
        assert abs(alt_s - alt_v[i]) <= TOL_M
    back_v = geo_to_ned(ref, lat_v, lon_v, alt_v)
    for i in range(ned.shape[0]):
        back_s = geodetic_to_ned(float(lat_v[i]), float(lon_v[i]), float(alt_v[i]), ref)
        assert np.all(np.abs(np.array(back_s) - back_v[i]) <= TOL_M), ned[i]


@pytest.mark.parametrize("ref", REFS, ids=lambda r: f"{r.lat_deg:g},{r.lon_deg:g}")
def test_round_trips(ref: GeoPoint) -> None:
    rng = np.random.default_rng(7)
    ned = _random_ned(rng, 500)
    # vectorised: NED -> geo -> NED
    lat, lon, alt = ned_to_geo(ref, ned)
    np.testing.assert_allclose(geo_to_ned(ref, lat, lon, alt), ned, rtol=0, atol=1e-6)
    # vectorised: geo -> NED -> geo
    back_lat, back_lon, back_alt = ned_to_geo(ref, geo_to_ned(ref, lat, lon, alt))
    np.testing.assert_allclose(back_lat, lat, rtol=0, atol=1e-10)
    np.testing.assert_allclose(back_lon, lon, rtol=0, atol=1e-10)
    np.testing.assert_allclose(back_alt, alt, rtol=0, atol=1e-9)
    # scalar
    for n, e, d in ned[::10]:
        la, lo, al = ned_to_geodetic(float(n), float(e), float(d), ref)
        assert np.allclose(geodetic_to_ned(la, lo, al, ref), (n, e, d), rtol=0, atol=1e-6)


def test_exact_at_the_reference() -> None:
    assert ned_to_geodetic(0.0, 0.0, 0.0, HOME) == (HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    assert geodetic_to_ned(HOME.lat_deg, HOME.lon_deg, HOME.alt_m, HOME) == (0.0, 0.0, 0.0)
    lat, lon, alt = ned_to_geo(HOME, np.zeros(3))
    assert (float(lat), float(lon), float(alt)) == (HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    assert np.array_equal(geo_to_ned(HOME, HOME.lat_deg, HOME.lon_deg, HOME.alt_m), np.zeros(3))


def test_scale_and_axes() -> None:
    # 1e-5 deg of latitude is R * pi / 180 * 1e-5 = ~1.112 m north; down is ref alt - alt
    north, east, down = geodetic_to_ned(HOME.lat_deg + 1e-5, HOME.lon_deg, HOME.alt_m + 3.0, HOME)
    assert north == pytest.approx(EARTH_RADIUS_M * math.radians(1e-5), rel=1e-8)
    assert abs(east) < 1e-9 and down == pytest.approx(-3.0)
    # east along a parallel shrinks with cos(lat)
    _, east, _ = geodetic_to_ned(HOME.lat_deg, HOME.lon_deg + 1e-5, HOME.alt_m, HOME)
    expected = EARTH_RADIUS_M * math.radians(1e-5) * math.cos(math.radians(HOME.lat_deg))
    assert east == pytest.approx(expected, rel=1e-6)


def test_vectorised_shapes() -> None:
    lat = np.full((4, 5), HOME.lat_deg)
    lon = np.full((4, 5), HOME.lon_deg)
    assert geo_to_ned(HOME, lat, lon).shape == (4, 5, 3)
    assert np.all(geo_to_ned(HOME, lat, lon)[..., 2] == 0.0)  # no altitude: down 0
    assert geo_to_ned(HOME, HOME.lat_deg, HOME.lon_deg).shape == (3,)
    la, lo, al = ned_to_geo(HOME, np.zeros((7, 3)))
    assert la.shape == lo.shape == al.shape == (7,)
    la, lo, al = ned_to_geo(HOME, [10.0, 20.0, 0.0])  # a plain list works
    assert la.shape == ()


@pytest.mark.parametrize(
    ("lat", "lon", "alt", "field"),
    [
        (90.0, 0.0, 0.0, "lat_deg"),
        (-90.0, 0.0, 0.0, "lat_deg"),
        (123.0, 0.0, 0.0, "lat_deg"),
        (math.nan, 0.0, 0.0, "lat_deg"),
        (0.0, 180.5, 0.0, "lon_deg"),
        (0.0, -math.inf, 0.0, "lon_deg"),
        (0.0, 0.0, 10000.5, "alt_m"),
        (0.0, 0.0, -1000.5, "alt_m"),
        (0.0, 0.0, math.nan, "alt_m"),
    ],
)
def test_geopoint_rejects(lat: float, lon: float, alt: float, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        GeoPoint(lat, lon, alt)


def test_geopoint_accepts_the_bounds_and_defaults_altitude() -> None:
    GeoPoint(89.999, -180.0, geo.MIN_ALT_M)
    GeoPoint(-89.999, 180.0, geo.MAX_ALT_M)
    assert GeoPoint(1.0, 2.0).alt_m == 0.0
    with pytest.raises(AttributeError):
        HOME.lat_deg = 0.0  # type: ignore[misc]


def test_one_geopoint_everywhere() -> None:
    from fcdapf_mav import emulator
    from fcdapf_mav.emulator import config
    from fcdapf_mav.logs import context, frames, tracks

    for mod in (emulator, config, frames, tracks, context):
        assert mod.GeoPoint is GeoPoint, mod.__name__
    assert not hasattr(frames, "ned_to_geo") and not hasattr(frames, "EARTH_RADIUS_M")

"""Vectorised planar geometry in the local north-east plane (metres).

Points are arrays of shape ``(..., 2)`` holding ``(north_m, east_m)``. Signed distances are negative
inside a shape, zero on its boundary, positive outside; every function broadcasts over the leading
point dimensions and over the shapes. The distances are computed by the compiled loops of
``kernels.py`` (a planner tick asks them of a handful of points, where NumPy's call overhead
would dominate).
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner import kernels


def clamp(x: np.ndarray | float, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """``np.clip(x, lo, hi)`` (NaN stays NaN) at a fraction of its cost on the planner's small
    arrays: ``np.clip`` spends microseconds per call checking dtype limits."""
    return np.minimum(np.maximum(x, lo), hi)


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis: ``np.linalg.norm(v, axis=-1)``, computed the same way
    (the square root of ``add.reduce`` of the squares) without its dispatch cost."""
    v = np.asarray(v, dtype=np.float64)
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)`` (rad)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def bearing(vec_ne: np.ndarray) -> np.ndarray:
    """Bearing of north-east vectors ``(..., 2)``: angle from north, clockwise positive (rad).

    This is the NED yaw convention: ``(cos b, sin b)`` is the unit vector ``(north, east)``.
    """
    vec_ne = np.asarray(vec_ne, dtype=np.float64)
    return np.arctan2(vec_ne[..., 1], vec_ne[..., 0])


def unit_from_bearing(bearing_rad: np.ndarray | float) -> np.ndarray:
    """Unit north-east vectors ``(..., 2)`` for bearings ``(...)`` (rad, clockwise from north)."""
    b = np.asarray(bearing_rad, dtype=np.float64)
    out = np.empty((*b.shape, 2))
    out[..., 0] = np.cos(b)
    out[..., 1] = np.sin(b)
    return out


def cross2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """z-component of the cross product of planar vectors ``(..., 2)`` taken as (north, east)."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def flat_points(points_ne_m: np.ndarray) -> np.ndarray:
    """Points ``(..., 2)`` as one contiguous ``(P, 2)`` float array for the kernels."""
    return np.ascontiguousarray(points_ne_m, dtype=np.float64).reshape(-1, 2)


def circle_signed_distance(
    points_ne_m: np.ndarray, centres_ne_m: np.ndarray, radii_m: np.ndarray
) -> np.ndarray:
    """Signed distance from points ``(..., 2)`` to circles ``(M, 2)``, ``(M,)`` -> ``(..., M)``
    (m): ``|p - c| - r``."""
    points_ne_m = np.asarray(points_ne_m)
    centres = np.ascontiguousarray(centres_ne_m, dtype=np.float64).reshape(-1, 2)
    radii = np.ascontiguousarray(radii_m, dtype=np.float64).reshape(-1)
    out = kernels.circle_signed_distance(flat_points(points_ne_m), centres, radii)
    return out.reshape(*points_ne_m.shape[:-1], centres.shape[0])


def segment_distance(points_ne_m: np.ndarray, a_ne_m: np.ndarray, b_ne_m: np.ndarray) -> np.ndarray:
    """Distance from points ``(..., 2)`` to segments ``a -> b`` of shape ``(S..., 2)`` (``a`` and
    ``b`` of the same shape).

    Returns ``(..., S...)``: the point dimensions first, then the segment dimensions. The closest
    point is ``a + t (b - a)`` with ``t = clamp((p - a).(b - a) / |b - a|^2, 0, 1)``; zero-length
    segments give the distance to the point ``a``.
    """
    points_ne_m = np.asarray(points_ne_m)
    a = np.asarray(a_ne_m, dtype=np.float64)
    b = np.asarray(b_ne_m, dtype=np.float64)
    if b.shape != a.shape:
        b = np.broadcast_to(b, a.shape)
    out = kernels.segment_distance(flat_points(points_ne_m), flat_points(a), flat_points(b))
    return out.reshape(*points_ne_m.shape[:-1], *a.shape[:-1])


def polygon_signed_area(vertices_ne_m: np.ndarray) -> float:
    """Signed area of a polygon ``(V, 2)`` with the ``cross2`` orientation (m^2)."""
    v = np.asarray(vertices_ne_m, dtype=np.float64)
    return 0.5 * float(np.sum(cross2(v, np.roll(v, -1, axis=0))))


def is_convex_polygon(vertices_ne_m: np.ndarray, tol: float = 1e-9) -> bool:
    """True if the polygon ``(V, 2)`` is strictly convex (no reflex vertex, non-zero area)."""
    v = np.asarray(vertices_ne_m, dtype=np.float64)
    if v.shape[0] < 3:
        return False
    e = np.roll(v, -1, axis=0) - v
    turns = cross2(e, np.roll(e, -1, axis=0))
    area = polygon_signed_area(v)
    if abs(area) <= tol:
        return False
    return bool(np.all(turns * np.sign(area) >= -tol))


def orient_positive(vertices_ne_m: np.ndarray) -> np.ndarray:
    """Return the polygon with positive ``cross2`` orientation (interior on the left of each
    edge)."""
    v = np.asarray(vertices_ne_m, dtype=np.float64)
    return v if polygon_signed_area(v) > 0.0 else v[::-1].copy()


def convex_polygons_signed_distance(
    points_ne_m: np.ndarray,
    vertices_ne_m: np.ndarray,
    valid: np.ndarray,
    edge_ends_ne_m: np.ndarray | None = None,
) -> np.ndarray:
    """Signed distance from points ``(..., 2)`` to convex polygons ``(P, V, 2)`` -> ``(..., P)``
    (m).

    Polygons with fewer than ``V`` vertices are padded: ``valid (P, V)`` marks the real edges (edge
    ``k`` runs from vertex ``k`` to the next valid vertex). Vertices must be positively oriented
    (:func:`orient_positive`). ``edge_ends_ne_m`` is :func:`polygon_edge_ends` of the polygons,
    for callers that ask many times about the same ones.
    """
    points_ne_m = np.asarray(points_ne_m)
    ends = polygon_edge_ends(vertices_ne_m, valid) if edge_ends_ne_m is None else edge_ends_ne_m
    out = kernels.convex_polygons_signed_distance(
        flat_points(points_ne_m),
        np.ascontiguousarray(vertices_ne_m, dtype=np.float64),
        np.ascontiguousarray(valid, dtype=np.bool_),
        np.ascontiguousarray(ends, dtype=np.float64),
    )
    return out.reshape(*points_ne_m.shape[:-1], vertices_ne_m.shape[0])


def polygon_edge_ends(vertices_ne_m: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """End vertex ``(P, V, 2)`` of each edge of padded polygons (see
    :func:`convex_polygons_signed_distance`)."""
    nxt = _next_valid_index(valid)
    return np.take_along_axis(vertices_ne_m, nxt[..., None], axis=1)


def _next_valid_index(valid: np.ndarray) -> np.ndarray:
    """Index of the next valid vertex (cyclically) for each vertex slot, shape ``(P, V)``."""
    n_valid = valid.sum(axis=1)
    idx = np.arange(valid.shape[1])[None, :]
    return np.where(idx + 1 < n_valid[:, None], idx + 1, 0)

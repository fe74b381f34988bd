"""Shortest collision-free paths among inflated obstacles, for the formation-time lower bound.

Each static obstacle inflated by the safety radius is replaced by a convex polygon *inscribed* in it
(its vertices lie on the inflated boundary: a regular polygon for a disc, offset edges plus sampled
corner arcs for a convex polygon). An inscribed polygon is contained in the true inflated obstacle,
so the free space only grows and the shortest path around the polygons is never longer than the true
one: the length found on the visibility graph of the polygon vertices is a rigorous lower bound (and
within about ``1 - cos(pi / n)`` of it). Map borders are ignored, which can only shorten paths
further.

The visibility test clips each candidate segment against each polygon shrunk by ``1e-7 m``
(Cyrus-Beck), so segments along an edge or through a shared vertex are visible.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from fcdapf_mav.planner.geometry import orient_positive, wrap_angle
from fcdapf_mav.planner.obstacles import CircleObstacle, ObstacleSet

_SHRINK_M = 1e-7


def inscribed_polygons(
    obstacles: ObstacleSet, inflate_m: float, n_circle: int = 64, n_arc: int = 8
) -> list[np.ndarray]:
    """Positively oriented convex polygons ``(V, 2)`` inscribed in each obstacle inflated by
    ``inflate_m``."""
    polys: list[np.ndarray] = []
    for o in obstacles.obstacles:
        if isinstance(o, CircleObstacle):
            a = np.linspace(0.0, 2.0 * math.pi, n_circle, endpoint=False)
            r = o.radius_m + inflate_m
            pts = np.asarray(o.centre_ne_m) + r * np.stack([np.cos(a), np.sin(a)], axis=1)
            polys.append(orient_positive(pts))
            continue
        v = orient_positive(np.asarray(o.vertices_ne_m, dtype=np.float64))
        if inflate_m <= 0.0:
            polys.append(v)
            continue
        normals = _outward_normals(v)  # normal of edge k: v[k] -> v[k+1]
        pts_list = []
        for k in range(v.shape[0]):
            n_in = normals[k - 1]
            n_out = normals[k]
            a0 = math.atan2(n_in[1], n_in[0])
            da = float(wrap_angle(math.atan2(n_out[1], n_out[0]) - a0))
            ang = a0 + da * np.linspace(0.0, 1.0, n_arc + 1)
            pts_list.append(v[k] + inflate_m * np.stack([np.cos(ang), np.sin(ang)], axis=1))
        polys.append(orient_positive(np.vstack(pts_list)))
    return polys


def _outward_normals(v: np.ndarray) -> np.ndarray:
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _halfplanes(polys: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pack polygons as ``n . x <= c`` half-planes: normals ``(P, E, 2)``, ``c (P, E)``,
    ``valid``."""
    e_max = max(p.shape[0] for p in polys)
    normals = np.zeros((len(polys), e_max, 2))
    offsets = np.zeros((len(polys), e_max))
    valid = np.zeros((len(polys), e_max), dtype=bool)
    for k, p in enumerate(polys):
        n = _outward_normals(p)
        normals[k, : len(p)] = n
        offsets[k, : len(p)] = np.einsum("ij,ij->i", n, p) - _SHRINK_M
        valid[k, : len(p)] = True
    return normals, offsets, valid


def segments_blocked(
    a: np.ndarray, b: np.ndarray, normals: np.ndarray, offsets: np.ndarray, valid: np.ndarray
) -> np.ndarray:
    """True where segment ``a (S, 2) -> b (S, 2)`` crosses the interior of any polygon ->
    ``(S,)``."""
    d = b - a
    num = offsets[None] - np.einsum("pek,sk->spe", normals, a)  # (S, P, E)
    den = np.einsum("pek,sk->spe", normals, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    entering = (den < 0.0) & valid
    exiting = (den > 0.0) & valid
    outside_parallel = (den == 0.0) & (num < 0.0) & valid
    t_in = np.max(np.where(entering, t, 0.0), axis=-1, initial=0.0)
    t_out = np.min(np.where(exiting, t, 1.0), axis=-1, initial=1.0)
    hit = (t_in < t_out) & ~np.any(outside_parallel, axis=-1)
    return np.any(hit, axis=-1)


def shortest_path_lengths(
    obstacles: ObstacleSet,
    inflate_m: float,
    starts_ne_m: np.ndarray,
    goals_ne_m: np.ndarray,
    n_circle: int = 64,
) -> np.ndarray:
    """Lower bound ``(N,)`` (m) on the collision-free path length from each start to its goal.

    ``starts_ne_m``, ``goals_ne_m``: ``(N, 2)``. Returns ``inf`` where no path exists.

    Only *tangent* edges enter the graph: a shortest path bends only at a polygon vertex it wraps
    around, so an edge ending at vertex ``v`` is kept only if ``v``'s two polygon neighbours lie on
    the same side of the edge's line (a standard reduction of the visibility graph; it leaves the
    shortest path unchanged). That cuts the candidate segments from ``O(V^2)`` to about four per
    pair of obstacles before the costly blocking test, so a map with a dozen obstacles takes
    milliseconds instead of minutes.
    """
    starts = np.atleast_2d(np.asarray(starts_ne_m, dtype=np.float64))
    goals = np.atleast_2d(np.asarray(goals_ne_m, dtype=np.float64))
    direct = np.linalg.norm(goals - starts, axis=1)
    if len(obstacles) == 0:
        return direct
    polys = inscribed_polygons(obstacles, inflate_m, n_circle=n_circle)
    normals, offsets, valid = _halfplanes(polys)
    verts = np.vstack(polys)
    prev = np.vstack([np.roll(p, 1, axis=0) for p in polys])
    nxt = np.vstack([np.roll(p, -1, axis=0) for p in polys])
    # A vertex strictly inside another obstacle is not on the obstacles' union boundary.
    side = np.einsum("pek,vk->vpe", normals, verts) - offsets[None]  # > 0 outside that edge
    inside_any = np.any(np.all(np.where(valid[None], side < -1e-6, True), axis=-1), axis=-1)
    keep = ~inside_any
    verts, prev, nxt = verts[keep], prev[keep], nxt[keep]
    nv = verts.shape[0]

    def tangent(at: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Edges along ``d (S, 2)`` leave vertices ``at (S,)`` without entering their polygon."""
        c1 = _cross(d, prev[at] - verts[at])
        c2 = _cross(d, nxt[at] - verts[at])
        return ((c1 >= -_TANGENT_EPS) & (c2 >= -_TANGENT_EPS)) | (
            (c1 <= _TANGENT_EPS) & (c2 <= _TANGENT_EPS)
        )

    ii, jj = np.triu_indices(nv, k=1)
    d = verts[jj] - verts[ii]
    cand = tangent(ii, d) & tangent(jj, d)
    ii, jj = ii[cand], jj[cand]
    free = ~_blocked_chunked(verts[ii], verts[jj], normals, offsets, valid)
    base_i, base_j = ii[free] + 2, jj[free] + 2  # nodes 0 and 1 are the start and the goal
    base_w = np.linalg.norm(verts[jj[free]] - verts[ii[free]], axis=1)
    vidx = np.arange(nv)
    out = np.empty(starts.shape[0])
    for k in range(starts.shape[0]):
        rows_i, rows_j, rows_w = [base_i], [base_j], [base_w]
        for node, p in ((0, starts[k]), (1, goals[k])):
            dv = verts - p
            ok = tangent(vidx, dv)
            ok[ok] = ~_blocked_chunked(
                np.repeat(p[None], ok.sum(), 0), verts[ok], normals, offsets, valid
            )
            rows_i.append(np.full(ok.sum(), node))
            rows_j.append(vidx[ok] + 2)
            rows_w.append(np.linalg.norm(dv[ok], axis=1))
        if not _blocked_chunked(starts[k][None], goals[k][None], normals, offsets, valid)[0]:
            out[k] = direct[k]
            continue
        graph = csr_matrix(
            (np.concatenate(rows_w), (np.concatenate(rows_i), np.concatenate(rows_j))),
            shape=(nv + 2, nv + 2),
        )
        out[k] = dijkstra(graph, directed=False, indices=0)[1]
    return out


_TANGENT_EPS = 1e-9
"""Tolerance (m^2) of the tangency test's cross products: collinear neighbours count as tangent."""


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _blocked_chunked(
    a: np.ndarray,
    b: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    valid: np.ndarray,
    chunk: int = 4096,
) -> np.ndarray:
    """:func:`segments_blocked` in chunks, bounding the ``(S, P, E)`` temporaries."""
    out = np.zeros(a.shape[0], dtype=bool)
    for k in range(0, a.shape[0], chunk):
        out[k : k + chunk] = segments_blocked(
            a[k : k + chunk], b[k : k + chunk], normals, offsets, valid
        )
    return out


def rest_to_rest_time_s(length_m: np.ndarray, speed_m_s: float, accel_m_s2: float) -> np.ndarray:
    """Minimum time (s) to fly ``length_m`` from rest to rest with speed and acceleration limits."""
    length = np.asarray(length_m, dtype=np.float64)
    v, a = speed_m_s, accel_m_s2
    cruise = length >= v * v / a
    with np.errstate(invalid="ignore"):
        return np.where(cruise, length / v + v / a, 2.0 * np.sqrt(np.maximum(length, 0.0) / a))

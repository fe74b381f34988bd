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
    """
    starts = np.atleast_2d(np.asarray(starts_ne_m, dtype=np.float64))
    goals = np.atleast_2d(np.asarray(goals_ne_m, dtype=np.float64))
    direct = np.linalg.norm(goals - starts, axis=1)
    if len(obstacles) == 0:
        return direct
    polys = inscribed_polygons(obstacles, inflate_m, n_circle=n_circle)
    normals, offsets, valid = _halfplanes(polys)
    verts = np.vstack(polys)
    # A vertex strictly inside another obstacle is not on the obstacles' union boundary.
    side = np.einsum("pek,vk->vpe", normals, verts) - offsets[None]  # > 0 outside that edge
    inside_any = np.any(np.all(np.where(valid[None], side < -1e-6, True), axis=-1), axis=-1)
    verts = verts[~inside_any]
    out = np.empty(starts.shape[0])
    for i in range(starts.shape[0]):
        nodes = np.vstack([starts[i], goals[i], verts])
        n = nodes.shape[0]
        ii, jj = np.triu_indices(n, k=1)
        blocked = segments_blocked(nodes[ii], nodes[jj], normals, offsets, valid)
        ii, jj = ii[~blocked], jj[~blocked]
        w = np.linalg.norm(nodes[ii] - nodes[jj], axis=1)
        graph = csr_matrix((w, (ii, jj)), shape=(n, n))
        out[i] = dijkstra(graph, directed=False, indices=0)[1]
    return out


def rest_to_rest_time_s(length_m: np.ndarray, speed_m_s: float, accel_m_s2: float) -> np.ndarray:
    """Minimum time (s) to fly ``length_m`` from rest to rest with speed and acceleration limits."""
    length = np.asarray(length_m, dtype=np.float64)
    v, a = speed_m_s, accel_m_s2
    cruise = length >= v * v / a
    with np.errstate(invalid="ignore"):
        return np.where(cruise, length / v + v / a, 2.0 * np.sqrt(np.maximum(length, 0.0) / a))

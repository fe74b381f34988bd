"""Compiled (numba) forms of the planner's per-tick geometry on small arrays.

A planner tick asks a dozen geometric questions of a few points (N vehicles, their 3 x 3
windows) against a few shapes; in NumPy each question costs tens of microseconds of call
overhead for nanoseconds of arithmetic, which is what bounds a sweep of thousands of runs. These
kernels answer them in one compiled call each. They are the same formulas as their NumPy
callers in ``geometry.py``, ``grid.py`` and ``safety.py`` (same operations in the same order,
no fast-math), so a flight is bit for bit the same with either; the callers keep the
broadcasting and the shapes, the kernels see flat ``(P, 2)`` point lists.

Everything here is ``cache=True`` and calls nothing outside this file, so numba's on-disk cache,
which watches only this file, is never stale.

**Compiled before a flight, never in it.** numba compiles a kernel on its first call for each new
set of argument types; the first flight after an install would compile them all in its first
planning ticks, about 10 s of one core, with the interpreter lock held in bursts, while the
vehicles are in OFFBOARD: PX4's offboard loss (1 s) fires. So each kernel the ground station
calls in flight declares the argument types it is called with (``@_flight``), and
:func:`compile_for_flight` compiles them (or loads them from the cache) before any vehicle arms.
A type it does not declare would still compile on its first call, so
``tests/gcs/test_flight_compiles.py`` flies missions in a fresh interpreter and fails on any kernel
compiled after :func:`compile_for_flight`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types


def _array(dtype: Any, ndim: int, layout: str = "C", readonly: bool = False) -> types.Array:
    return types.Array(dtype, ndim, layout, readonly=readonly)


_F8, _I8 = types.float64, types.int64
_F1, _F2, _F3 = (_array(types.float64, n) for n in (1, 2, 3))
_F1_RO = _array(types.float64, 1, readonly=True)
"""``GridMap.origin``: a read-only array (a cached property nobody may change)."""
_F2_ANY = _array(types.float64, 2, "A")
"""A column slice, ``pos[:, :2]`` of an ``(N, 3)`` array."""
_B1, _B2, _B3 = (_array(types.bool_, n) for n in (1, 2, 3))
_I1, _I2 = (_array(types.intp, n) for n in (1, 2))
_I8_1 = _array(types.int8, 1)

_FLIGHT: dict[str, tuple[Any, tuple[tuple[Any, ...], ...]]] = {}
"""Kernel name -> (dispatcher, the argument types a flight calls it with)."""


def _flight(*signatures: tuple[Any, ...]) -> Callable[[Callable[..., Any]], Any]:
    """``njit(cache=True)``, and the argument types the ground station calls the kernel with in
    flight, for :func:`compile_for_flight`."""

    def decorate(fn: Callable[..., Any]) -> Any:
        dispatcher = njit(cache=True)(fn)
        _FLIGHT[fn.__name__] = (dispatcher, signatures)
        return dispatcher

    return decorate


def compile_for_flight() -> float:
    """Compile every kernel a flight calls, for the argument types it calls it with (from numba's
    on-disk cache after the first time: about 10 s once per install, then well under 1 s);
    returns the seconds taken. Idempotent and cheap once done in a process."""
    t0 = time.perf_counter()
    for dispatcher, signatures in _FLIGHT.values():
        for signature in signatures:
            dispatcher.compile(signature)
    return time.perf_counter() - t0


@njit(cache=True, inline="always")
def _dist(an: float, ae: float, bn: float, be: float) -> float:
    """``|a - b|`` of two north/east points: ``sqrt(dn^2 + de^2)``, as ``np.linalg.norm``."""
    dn, de = an - bn, ae - be
    return math.sqrt(dn * dn + de * de)


@njit(cache=True)
def circle_signed_distance(
    points: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """``(P, M)``: signed distance from points ``(P, 2)`` to circles ``(M, 2)``, ``(M,)``."""
    n_p, n_m = points.shape[0], centres.shape[0]
    out = np.empty((n_p, n_m))
    for i in range(n_p):
        for j in range(n_m):
            out[i, j] = _dist(points[i, 0], points[i, 1], centres[j, 0], centres[j, 1]) - radii[j]
    return out


@njit(cache=True, inline="always")
def _segment_distance(pn: float, pe: float, an: float, ae: float, bn: float, be: float) -> float:
    abn, abe = bn - an, be - ae
    denom = abn * abn + abe * abe
    apn, ape = pn - an, pe - ae
    if denom > 0.0:
        t = min(max((apn * abn + ape * abe) / denom, 0.0), 1.0)
    else:
        t = 0.0
    return _dist(pn, pe, an + t * abn, ae + t * abe)


@_flight((_F2, _F2, _F2))
def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(P, S)``: distance from points ``(P, 2)`` to segments ``a -> b`` ``(S, 2)``."""
    n_p, n_s = points.shape[0], a.shape[0]
    out = np.empty((n_p, n_s))
    for i in range(n_p):
        for j in range(n_s):
            out[i, j] = _segment_distance(
                points[i, 0], points[i, 1], a[j, 0], a[j, 1], b[j, 0], b[j, 1]
            )
    return out


@njit(cache=True)
def convex_polygons_signed_distance(
    points: np.ndarray, vertices: np.ndarray, valid: np.ndarray, ends: np.ndarray
) -> np.ndarray:
    """``(P, Q)``: signed distance from points ``(P, 2)`` to padded convex polygons ``(Q, V, 2)``
    (``valid (Q, V)`` marks real edges, ``ends`` their end vertices; see ``geometry.py``)."""
    n_p, n_q, n_v = points.shape[0], vertices.shape[0], vertices.shape[1]
    out = np.empty((n_p, n_q))
    for i in range(n_p):
        pn, pe = points[i, 0], points[i, 1]
        for q in range(n_q):
            dmin = np.inf
            inside = True
            for k in range(n_v):
                if not valid[q, k]:
                    continue
                an, ae = vertices[q, k, 0], vertices[q, k, 1]
                bn, be = ends[q, k, 0], ends[q, k, 1]
                d = _segment_distance(pn, pe, an, ae, bn, be)
                if d < dmin:
                    dmin = d
                side = (bn - an) * (pe - ae) - (be - ae) * (pn - an)
                if not side >= 0.0:
                    inside = False
            out[i, q] = -dmin if inside else dmin
    return out


@_flight((_F2, _F2, _F1, _I1, _F3, _B2, _F3, _I1, _I8))
def obstacle_signed_distance(
    points: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    circle_ids: np.ndarray,
    vertices: np.ndarray,
    valid: np.ndarray,
    ends: np.ndarray,
    polygon_ids: np.ndarray,
    n_obstacles: int,
) -> np.ndarray:
    """``(P, M)``: ``ObstacleSet.signed_distance`` of points ``(P, 2)``, the circles' columns
    (``circle_ids``) from :func:`circle_signed_distance`, the polygons' (``polygon_ids``) from
    :func:`convex_polygons_signed_distance`, in one call."""
    n_p = points.shape[0]
    out = np.empty((n_p, n_obstacles))
    if circle_ids.size:
        c = circle_signed_distance(points, centres, radii)
        for i in range(n_p):
            for q in range(circle_ids.size):
                out[i, circle_ids[q]] = c[i, q]
    if polygon_ids.size:
        g = convex_polygons_signed_distance(points, vertices, valid, ends)
        for i in range(n_p):
            for q in range(polygon_ids.size):
                out[i, polygon_ids[q]] = g[i, q]
    return out


@njit(cache=True)
def known_occupied(
    cells: np.ndarray, rows: np.ndarray, stack: np.ndarray, set_id: np.ndarray
) -> np.ndarray:
    """``(P,)`` bool: cell ``cells[p]`` (``(P, 2)`` indices) is occupied in the known map of
    vehicle ``rows[p]`` (layer ``set_id[row]`` of ``stack (L, n_north, n_east)``); off-map
    cells are occupied."""
    n_north, n_east = stack.shape[1], stack.shape[2]
    out = np.empty(cells.shape[0], dtype=np.bool_)
    for p in range(cells.shape[0]):
        ci, cj = cells[p, 0], cells[p, 1]
        if ci < 0 or ci >= n_north or cj < 0 or cj >= n_east:
            out[p] = True
        else:
            out[p] = stack[set_id[rows[p]], ci, cj]
    return out


@_flight((_F2_ANY, _F1_RO, _F8, _I2, _B3, _I1, _I2, _F2))
def window_geometry(
    pos: np.ndarray,
    origin: np.ndarray,
    cell_m: float,
    offsets: np.ndarray,
    stack: np.ndarray,
    set_id: np.ndarray,
    nb: np.ndarray,
    goals: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The static part of a tick's context (``GridPotentialPlanner._context``) for positions
    ``(N, 2)``: each vehicle's cell clipped into the map ``(N, 2)``, its window cells
    ``cell + offsets (K, 2)`` as ``(N, K, 2)``, their centres ``(N, K, 2)`` (m), whether each is
    off the map or known occupied ``(N, K)`` (``known_occupied``), the centres' distances to the
    neighbours ``nb (N, J)`` ``(N, K, J)`` (m) and each vehicle's distance to its goal ``(N,)``
    (m): ``GridMap.cell_of`` / ``centre_of`` and ``geometry.norm``, operation for operation."""
    n, k_cells, j_nb = pos.shape[0], offsets.shape[0], nb.shape[1]
    n_north, n_east = stack.shape[1], stack.shape[2]
    cell = np.empty((n, 2), dtype=np.intp)
    cells = np.empty((n, k_cells, 2), dtype=np.intp)
    centres = np.empty((n, k_cells, 2))
    blocked = np.empty((n, k_cells), dtype=np.bool_)
    nb_dist = np.empty((n, k_cells, j_nb))
    dist_goal = np.empty(n)
    for i in range(n):
        ci = min(max(math.floor((pos[i, 0] - origin[0]) / cell_m), 0), n_north - 1)
        cj = min(max(math.floor((pos[i, 1] - origin[1]) / cell_m), 0), n_east - 1)
        cell[i, 0], cell[i, 1] = ci, cj
        for k in range(k_cells):
            a, b = ci + offsets[k, 0], cj + offsets[k, 1]
            cells[i, k, 0], cells[i, k, 1] = a, b
            cn = origin[0] + (float(a) + 0.5) * cell_m
            ce = origin[1] + (float(b) + 0.5) * cell_m
            centres[i, k, 0], centres[i, k, 1] = cn, ce
            off = a < 0 or a >= n_north or b < 0 or b >= n_east
            blocked[i, k] = True if off else stack[set_id[i], a, b]
            for q in range(j_nb):
                o = nb[i, q]
                nb_dist[i, k, q] = _dist(cn, ce, pos[o, 0], pos[o, 1])
        dist_goal[i] = _dist(pos[i, 0], pos[i, 1], goals[i, 0], goals[i, 1])
    return cell, cells, centres, blocked, nb_dist, dist_goal


@_flight((_F2, _I8, _F8))
def nearest_neighbours(pos: np.ndarray, j: int, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``window.neighbours`` by its distance matrix: for positions ``(N, 2)`` the ``j`` nearest
    other vehicles of each ``(N, j)`` (nearest first, ties in index order: a stable sort of the
    squared distances, the vehicle itself last) and whether each is within ``radius_m``."""
    n = pos.shape[0]
    order = np.empty((n, j), dtype=np.intp)
    mask = np.empty((n, j), dtype=np.bool_)
    d2 = np.empty(n)
    r2 = radius_m * radius_m
    for i in range(n):
        for q in range(n):
            dn, de = pos[i, 0] - pos[q, 0], pos[i, 1] - pos[q, 1]
            d2[q] = dn * dn + de * de
        d2[i] = np.inf
        idx = np.argsort(d2, kind="mergesort")
        for q in range(j):
            order[i, q] = idx[q]
            mask[i, q] = d2[idx[q]] <= r2
    return order, mask


@njit(cache=True)
def max_abs(a: np.ndarray) -> float:
    """``np.abs(a).max()`` (NaN if an element is NaN, as NumPy's; NaN for an empty array, where
    NumPy raises): the simulator's stall test, every step."""
    m = 0.0 if a.size else np.nan
    for x in a.flat:
        y = abs(x)
        if not y <= m:
            m = y  # a NaN wins, as in np.max
            if m != m:
                return m
    return m


@njit(cache=True)
def _pairwise_sum(a: np.ndarray) -> float:
    """``a.sum()`` of a 1-D float array as NumPy adds it up (its pairwise summation: plain below
    8 items, eight running sums up to 128, halves above), so that a compiled sum of more than
    seven terms is the same number to the last bit (tests/planner/test_planner_kernels.py)."""
    n = a.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
        r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
        i = 8
        while i < n - (n % 8):
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[i]
            i += 1
        return res
    half = n // 2
    half -= half % 8
    return _pairwise_sum(a[:half]) + _pairwise_sum(a[half:])


@_flight((_F3, _F2, _F8, _B2))
def window_repulsion(
    dist: np.ndarray, k: np.ndarray, length_scale_m: float, mask: np.ndarray
) -> np.ndarray:
    """``potential.repulsion`` at a tick's window cells: ``sum_j k_ij L / d_ikj`` over ``dist (N,
    K, J)`` (m) with per-vehicle gains ``k (N, J)`` and ``mask (N, J)``; ``inf`` for a distance
    <= 0, 0 for a gain <= 0 or a masked term. ``(N, K)``."""
    n, k_cells, m = dist.shape
    out = np.empty((n, k_cells))
    terms = np.empty(m)
    for i in range(n):
        for c in range(k_cells):
            for j in range(m):
                g = k[i, j]
                d = dist[i, c, j]
                t = g * length_scale_m / max(d, 1e-300) if d > 0.0 else np.inf
                terms[j] = t if (g > 0.0 and mask[i, j]) else 0.0
            out[i, c] = _pairwise_sum(terms)
    return out


@_flight((_F2, _F1_RO, _F8, _B3, _I1, _F2, _F1, _B2))
def safe_points(
    points: np.ndarray,
    origin: np.ndarray,
    cell_m: float,
    stack: np.ndarray,
    set_id: np.ndarray,
    moving: np.ndarray,
    radii_infl: np.ndarray,
    visible: np.ndarray,
) -> np.ndarray:
    """``(N,)`` bool: point ``i`` (``(N, 2)``) is on the map, in a cell vehicle ``i`` knows
    free, and outside every visible inflated moving disc (``safety.is_safe``)."""
    n_north, n_east = stack.shape[1], stack.shape[2]
    out = np.empty(points.shape[0], dtype=np.bool_)
    for i in range(points.shape[0]):
        ci = math.floor((points[i, 0] - origin[0]) / cell_m)
        cj = math.floor((points[i, 1] - origin[1]) / cell_m)
        ok = 0 <= ci < n_north and 0 <= cj < n_east and not stack[set_id[i], ci, cj]
        if ok:
            for j in range(moving.shape[0]):
                if not visible[i, j]:
                    continue
                d = _dist(points[i, 0], points[i, 1], moving[j, 0], moving[j, 1])
                if not d - radii_infl[j] >= 0.0:
                    ok = False
                    break
        out[i] = ok
    return out


@njit(cache=True)
def point_mass_step(
    pos: np.ndarray,
    vel: np.ndarray,
    setpoint: np.ndarray,
    vel_ff: np.ndarray,
    kp: float,
    max_speed: float,
    max_accel: float,
    dt: float,
) -> None:
    """One step of ``sim.PointMassModel`` on ``(N, 3)`` positions and velocities, in place."""
    for i in range(pos.shape[0]):
        c0 = vel_ff[i, 0] + kp * (setpoint[i, 0] - pos[i, 0])
        c1 = vel_ff[i, 1] + kp * (setpoint[i, 1] - pos[i, 1])
        c2 = vel_ff[i, 2] + kp * (setpoint[i, 2] - pos[i, 2])
        speed = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        f = min(1.0, max_speed / max(speed, 1e-12))
        d0 = c0 * f - vel[i, 0]
        d1 = c1 * f - vel[i, 1]
        d2 = c2 * f - vel[i, 2]
        dv = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        g = min(1.0, max_accel * dt / max(dv, 1e-12))
        vel[i, 0] += d0 * g
        vel[i, 1] += d1 * g
        vel[i, 2] += d2 * g
        pos[i, 0] += vel[i, 0] * dt
        pos[i, 1] += vel[i, 1] * dt
        pos[i, 2] += vel[i, 2] * dt


@njit(cache=True, inline="always")
def _node_index(x: float, axis: np.ndarray) -> float:
    """``np.interp(x, axis, arange(axis.size))``: the fractional node index of ``x``, clamped to
    the axis, by NumPy's formula (slope times offset plus the left node)."""
    n = axis.size
    if x != x:
        raise ValueError("fuzzy surface lookup: an input is NaN")
    if x >= axis[n - 1]:
        return float(n - 1)
    if x < axis[0]:
        return 0.0
    lo, hi = 0, n - 1
    while hi - lo > 1:  # axis[lo] <= x < axis[hi]
        mid = (lo + hi) // 2
        if axis[mid] <= x:
            lo = mid
        else:
            hi = mid
    if axis[lo] == x:
        return float(lo)
    slope = (float(lo + 1) - float(lo)) / (axis[lo + 1] - axis[lo])
    return slope * (x - axis[lo]) + float(lo)


@_flight((_F1, _F1, _F1, _F1, _F1, _F1, _F2))
def trilinear_lookup(
    x0: np.ndarray,
    x1: np.ndarray,
    x2: np.ndarray,
    axis0: np.ndarray,
    axis1: np.ndarray,
    axis2: np.ndarray,
    table: np.ndarray,
) -> np.ndarray:
    """``(P, 2)``: the two outputs of ``table`` (``(n0 * n1 * n2, 2)``, C order) interpolated
    trilinearly at the points ``(x0, x1, x2)`` (``(P,)`` each), as ``FuzzySurface.lookup`` does
    it in NumPy: node index per axis, then lerps along axis 2, axis 1, axis 0."""
    n1, n2 = axis1.size, axis2.size
    out = np.empty((x0.size, 2))
    for p in range(x0.size):
        f0 = _node_index(x0[p], axis0)
        f1 = _node_index(x1[p], axis1)
        f2 = _node_index(x2[p], axis2)
        k0 = min(int(f0), axis0.size - 2)
        k1 = min(int(f1), n1 - 2)
        k2 = min(int(f2), n2 - 2)
        w0, w1, w2 = f0 - k0, f1 - k1, f2 - k2
        base = k0 * (n1 * n2) + k1 * n2 + k2
        for o in range(2):
            v = np.empty(4)  # after the axis-2 lerp: index a * 2 + b
            for a in range(2):
                for b in range(2):
                    i = base + a * (n1 * n2) + b * n2
                    v[a * 2 + b] = table[i, o] + (table[i + 1, o] - table[i, o]) * w2
            u0 = v[0] + (v[1] - v[0]) * w1
            u1 = v[2] + (v[3] - v[2]) * w1
            out[p, o] = u0 + (u1 - u0) * w0
    return out


@_flight((_F2_ANY, _F2, _F2, _F2, _B2, _F8, _F2, _F2, _F1, _B2, _F2, _I2, _B2, _F8, _F8))
def approach_clearance(
    pos: np.ndarray,
    probe: np.ndarray,
    sd0: np.ndarray,
    sd1: np.ndarray,
    known: np.ndarray,
    safety_m: float,
    moving: np.ndarray,
    moving_vel: np.ndarray,
    radii_infl: np.ndarray,
    visible: np.ndarray,
    vel: np.ndarray,
    nb: np.ndarray,
    nb_mask: np.ndarray,
    min_separation_m: float,
    tau: float,
) -> np.ndarray:
    """``(N,)``: the fuzzy clearance of ``GridPotentialPlanner._clearance``: the nearest known
    static obstacle (signed distances ``sd0`` from the positions, ``sd1`` from the probes),
    visible moving obstacle or neighbour that the step to ``probe`` approaches; 1e9 if none."""
    n = pos.shape[0]
    out = np.empty(n)
    for i in range(n):
        c = np.inf
        for j in range(sd0.shape[1]):
            if known[i, j] and sd1[i, j] < sd0[i, j]:
                c = min(c, sd0[i, j] - safety_m)
        for j in range(moving.shape[0]):
            if not visible[i, j]:
                continue
            m1n = moving[j, 0] + moving_vel[j, 0] * tau
            m1e = moving[j, 1] + moving_vel[j, 1] * tau
            if _dist(probe[i, 0], probe[i, 1], m1n, m1e) < _dist(pos[i, 0], pos[i, 1], m1n, m1e):
                d = _dist(pos[i, 0], pos[i, 1], moving[j, 0], moving[j, 1])
                c = min(c, d - radii_infl[j])
        for k in range(nb.shape[1]):
            if not nb_mask[i, k]:
                continue
            q = nb[i, k]
            q1n = pos[q, 0] + vel[q, 0] * tau
            q1e = pos[q, 1] + vel[q, 1] * tau
            if _dist(q1n, q1e, probe[i, 0], probe[i, 1]) < _dist(q1n, q1e, pos[i, 0], pos[i, 1]):
                d = _dist(pos[q, 0], pos[q, 1], pos[i, 0], pos[i, 1])
                c = min(c, d - min_separation_m)
        out[i] = c if math.isfinite(c) else 1e9
    return out


@_flight((_F2_ANY, _F3, _F2, _B1, _F2, _F1, _F1, _F8, _F8, _F8))
def moving_window(
    pos: np.ndarray,
    centres: np.ndarray,
    moving: np.ndarray,
    seen: np.ndarray,
    moving_vel: np.ndarray,
    radii: np.ndarray,
    radii_infl: np.ndarray,
    sensor_range_m: float,
    horizon_s: float,
    half_diagonal_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The moving-obstacle part of a tick's context (``GridPotentialPlanner._context``): for
    positions ``(N, 2)``, window centres ``(N, K, 2)`` and obstacles ``(M, 2)`` (``seen (M,)``;
    an unseen one at 0 with velocity 0) returns ``visible (N, M)``, the window cells'
    distance to the inflated discs ``(N, K, M)`` (inf if not visible), the corridor ends
    ``(M, 2)`` and ``(N, K)`` whether a visible corridor covers the cell."""
    n, k_cells, m = centres.shape[0], centres.shape[1], moving.shape[0]
    visible = np.zeros((n, m), dtype=np.bool_)
    sd = np.full((n, k_cells, m), np.inf)
    ends = np.empty((m, 2))
    covered = np.zeros((n, k_cells), dtype=np.bool_)
    for j in range(m):
        ends[j, 0] = moving[j, 0] + moving_vel[j, 0] * horizon_s
        ends[j, 1] = moving[j, 1] + moving_vel[j, 1] * horizon_s
    for i in range(n):
        for j in range(m):
            d = _dist(pos[i, 0], pos[i, 1], moving[j, 0], moving[j, 1])
            visible[i, j] = seen[j] and d - radii[j] <= sensor_range_m
            if not visible[i, j]:
                continue
            for k in range(k_cells):
                cn, ce = centres[i, k, 0], centres[i, k, 1]
                sd[i, k, j] = _dist(cn, ce, moving[j, 0], moving[j, 1]) - radii_infl[j]
                d = _segment_distance(cn, ce, moving[j, 0], moving[j, 1], ends[j, 0], ends[j, 1])
                if d - radii_infl[j] < half_diagonal_m:
                    covered[i, k] = True
    return visible, sd, ends, covered


@_flight((_I1, _I2, _B2, _B2, _I1, _I2, _I8_1, _I1, _I1, _I1, _I2, _I8_1, _F2, _F1_RO, _F8, _I1))
def wall_follow(
    walling: np.ndarray,
    cell: np.ndarray,
    free: np.ndarray,
    dir_free: np.ndarray,
    goal_dir: np.ndarray,
    offsets: np.ndarray,
    mode: np.ndarray,
    lost: np.ndarray,
    dirs: np.ndarray,
    hand: np.ndarray,
    wall_cell: np.ndarray,
    status: np.ndarray,
    target: np.ndarray,
    origin: np.ndarray,
    cell_m: float,
    codes: np.ndarray,
) -> None:
    """FCDAPF's wall-following step for the escaping vehicles ``walling (W,)``, in place (the
    per-vehicle loop of ``FCDAPF.adjust_targets`` and ``FCDAPF._decide``, one vehicle at a time
    in the same order, integer logic and the cell centre ``origin + (idx + 0.5) * cell_m`` as
    ``GridMap.centre_of``).

    ``cell (N, 2)`` each vehicle's cell, ``free (N, 9)`` / ``dir_free (N, 8)`` its free window
    cells and directions, ``goal_dir (N,)`` the direction of its goal (0..7), ``offsets (9, 2)``
    the window (``WINDOW_OFFSETS``); state updated: ``mode``, ``lost``, ``dirs``, ``wall_cell
    (N, 2)``; output: ``status (N,)`` and ``target (N, 2)`` of the escaping vehicles. ``codes``
    = (APPROACH, FOLLOW, CENTRE, LOCAL_MINIMUM, ESCAPING)."""
    approach, follow, centre, local_min, escaping = codes[0], codes[1], codes[2], codes[3], codes[4]
    for w in range(walling.shape[0]):
        i = walling[w]
        dn, de = wall_cell[i, 0] - cell[i, 0], wall_cell[i, 1] - cell[i, 1]
        cheb = max(abs(dn), abs(de))
        blocked_target = False
        if cheb == 1:
            for k in range(offsets.shape[0]):
                if offsets[k, 0] == dn and offsets[k, 1] == de:
                    blocked_target = not free[i, k]
                    break
        if wall_cell[i, 0] < 0 or cheb != 1 or blocked_target:
            # FCDAPF._decide: the next window index of vehicle i
            all_free = True
            for k in range(8):
                all_free = all_free and dir_free[i, k]
            if mode[i] == follow and all_free:
                lost[i] += 1
                if lost[i] > 8:
                    mode[i] = approach
            else:
                lost[i] = 0
            k_next = centre
            decided = False
            g = goal_dir[i]
            if mode[i] == approach:
                if dir_free[i, g]:
                    dirs[i] = g
                    k_next = g
                    decided = True
                else:
                    mode[i] = follow
                    dirs[i] = (g + 2 * hand[i]) % 8
            if not decided:
                s, h = hand[i], dirs[i]
                for m in (-2, -1, 0, 1, 2, 3, 4):
                    k = (h + m * s) % 8
                    if dir_free[i, k]:
                        dirs[i] = k
                        k_next = k
                        break
            wall_cell[i, 0] = cell[i, 0] + offsets[k_next, 0]
            wall_cell[i, 1] = cell[i, 1] + offsets[k_next, 1]
        if wall_cell[i, 0] == cell[i, 0] and wall_cell[i, 1] == cell[i, 1]:
            status[i] = local_min
        else:
            status[i] = escaping
        target[i, 0] = origin[0] + (float(wall_cell[i, 0]) + 0.5) * cell_m
        target[i, 1] = origin[1] + (float(wall_cell[i, 1]) + 0.5) * cell_m

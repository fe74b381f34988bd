"""The compiled geometry kernels against the NumPy formulas they replace, bit for bit: a flight
must not depend on which of the two computed it (kernels.py)."""

from __future__ import annotations

import numpy as np
import pytest

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.geometry import orient_positive, polygon_edge_ends

RNG = np.random.default_rng(7)


def np_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = np.einsum("...i,...i->...", ab, ab)
    safe = np.where(denom > 0.0, denom, 1.0)
    ap = p[:, None, :] - a[None]
    t = np.minimum(np.maximum(np.einsum("...i,...i->...", ap, ab) / safe, 0.0), 1.0)
    t = np.where(denom > 0.0, t, 0.0)
    d = p[:, None, :] - (a + t[..., None] * ab)
    return np.sqrt(np.einsum("...i,...i->...", d, d))


def test_circles_and_segments_match_numpy_exactly():
    p = RNG.uniform(-50, 50, (200, 2))
    c = RNG.uniform(-50, 50, (7, 2))
    r = RNG.uniform(0.5, 9, 7)
    diff = p[:, None, :] - c
    want = np.sqrt(np.einsum("...i,...i->...", diff, diff)) - r
    np.testing.assert_array_equal(kernels.circle_signed_distance(p, c, r), want)
    a = RNG.uniform(-50, 50, (9, 2))
    b = a + RNG.uniform(-10, 10, (9, 2))
    b[3] = a[3]  # a zero-length segment
    np.testing.assert_array_equal(kernels.segment_distance(p, a, b), np_segment_distance(p, a, b))


def test_polygons_match_numpy_exactly_and_sign_inside():
    square = orient_positive(np.array([[0.0, 0.0], [0.0, 10.0], [10.0, 10.0], [10.0, 0.0]]))
    tri = orient_positive(np.array([[20.0, 20.0], [30.0, 20.0], [20.0, 35.0]]))
    verts = np.zeros((2, 4, 2))
    valid = np.zeros((2, 4), dtype=bool)
    verts[0], valid[0] = square, True
    verts[1, :3], verts[1, 3], valid[1, :3] = tri, tri[-1], True
    ends = polygon_edge_ends(verts, valid)
    p = np.vstack([RNG.uniform(-10, 40, (300, 2)), [[5.0, 5.0], [22.0, 22.0]]])
    got = kernels.convex_polygons_signed_distance(p, verts, valid, ends)
    segs = np_segment_distance(p, verts.reshape(-1, 2), ends.reshape(-1, 2)).reshape(-1, 2, 4)
    dmin = np.where(valid, segs, np.inf).min(axis=-1)
    e, w = ends - verts, p[:, None, None, :] - verts
    side = e[..., 0] * w[..., 1] - e[..., 1] * w[..., 0]
    inside = np.all(np.where(valid, side >= 0.0, True), axis=-1)
    np.testing.assert_array_equal(got, np.where(inside, -dmin, dmin))
    assert got[-2, 0] == pytest.approx(-5.0) and got[-1, 1] < 0.0


def test_an_obstacle_set_is_its_circles_and_polygons_in_their_columns():
    """``ObstacleSet.signed_distance`` (one kernel call) puts each circle's and each polygon's
    distances in that obstacle's column, the same numbers as the per-kind kernels; shapes kept."""
    from fcdapf_mav.planner.obstacles import CircleObstacle, ObstacleSet, PolygonObstacle

    square = ((0.0, 0.0), (0.0, 10.0), (10.0, 10.0), (10.0, 0.0))
    tri = ((20.0, 20.0), (30.0, 20.0), (20.0, 35.0))
    obstacles = ObstacleSet.of(
        [
            CircleObstacle((40.0, 5.0), 3.0),
            PolygonObstacle(square),
            CircleObstacle((-8.0, 12.0), 1.5),
            PolygonObstacle(tri),
        ]
    )
    p = RNG.uniform(-10, 40, (4, 25, 2))
    got = obstacles.signed_distance(p)
    assert got.shape == (4, 25, 4)
    flat = p.reshape(-1, 2)
    circles = kernels.circle_signed_distance(
        flat, obstacles.circle_centres_ne_m, obstacles.circle_radii_m
    )
    polygons = kernels.convex_polygons_signed_distance(
        flat,
        obstacles.polygon_vertices_ne_m,
        obstacles.polygon_valid,
        obstacles.polygon_edge_ends_ne_m,
    )
    want = np.stack([circles[:, 0], polygons[:, 0], circles[:, 1], polygons[:, 1]], axis=1)
    np.testing.assert_array_equal(got.reshape(-1, 4), want)
    assert ObstacleSet.of([]).signed_distance(p).shape == (4, 25, 0)


def test_point_mass_step_matches_the_numpy_model_exactly():
    n, kp, vmax, amax, dt = 6, 1.5, 5.0, 2.0, 0.02
    pos, vel = RNG.uniform(-20, 20, (n, 3)), RNG.uniform(-6, 6, (n, 3))
    sp, ff = RNG.uniform(-20, 20, (n, 3)), RNG.uniform(-3, 3, (n, 3))
    v_cmd = ff + kp * (sp - pos)
    v_cmd = v_cmd * np.minimum(
        1.0, vmax / np.maximum(np.linalg.norm(v_cmd, axis=1, keepdims=True), 1e-12)
    )
    dv = v_cmd - vel
    dv = dv * np.minimum(
        1.0, amax * dt / np.maximum(np.linalg.norm(dv, axis=1, keepdims=True), 1e-12)
    )
    want_vel = vel + dv
    want_pos = pos + want_vel * dt
    kernels.point_mass_step(pos, vel, sp, ff, kp, vmax, amax, dt)
    np.testing.assert_array_equal(vel, want_vel)
    np.testing.assert_array_equal(pos, want_pos)


def test_occupancy_and_safety_checks():
    stack = np.zeros((2, 5, 6), dtype=bool)
    stack[1, 2, 3] = True
    set_id = np.array([0, 1], dtype=np.intp)
    cells = np.array([[2, 3], [2, 3], [-1, 0], [4, 6]], dtype=np.intp)
    rows = np.array([0, 1, 0, 1], dtype=np.intp)
    assert kernels.known_occupied(cells, rows, stack, set_id).tolist() == [False, True, True, True]
    pts = np.array([[2.5, 3.5], [2.5, 3.5]])
    none = np.zeros((0, 2))
    ok = kernels.safe_points(
        pts, np.zeros(2), 1.0, stack, set_id, none, np.zeros(0), np.zeros((2, 0), bool)
    )
    assert ok.tolist() == [True, False]
    disc = np.array([[2.0, 3.0]])
    seen = np.array([[True], [False]])
    ok = kernels.safe_points(
        pts, np.zeros(2), 1.0, stack, np.array([0, 0]), disc, np.array([1.0]), seen
    )
    assert ok.tolist() == [False, True]


def np_lookup(surface, d, c, h):
    """The NumPy trilinear lookup the kernel replaced: ``np.interp`` node indices, one gather of
    the 8 corners, lerps along axis 2, 1, 0."""
    _, nc, nh = surface.speed_frac.shape
    table = np.stack([surface.speed_frac, surface.turn_rad], axis=-1).reshape(-1, 2)
    corners = np.array([(a * nc + b) * nh + e for a in (0, 1) for b in (0, 1) for e in (0, 1)])
    base, weights = 0, []
    for x, axis, stride in zip((d, c, h), surface.axes, (nc * nh, nh, 1), strict=True):
        f = np.interp(x, axis, np.arange(axis.size, dtype=np.float64))
        k = np.minimum(f.astype(np.intp), axis.size - 2)
        base = base + k * stride
        weights.append(f - k)
    v = table[np.asarray(base)[..., None] + corners].reshape(*np.shape(d), 2, 2, 2, 2)
    for w in weights[::-1]:
        v = (
            v[..., 0, :]
            + (v[..., 1, :] - v[..., 0, :]) * np.asarray(w)[..., *([None] * (v.ndim - 2))]
        )
    return v[..., 0], v[..., 1]


def test_fuzzy_lookup_matches_numpy_exactly():
    from fcdapf_mav.planner.fuzzy import default_surface

    s = default_surface()
    n = 3000
    d = RNG.uniform(-2, 30, n)
    c = RNG.uniform(-1, 12, n)
    h = RNG.uniform(-np.pi, np.pi, n)
    # nodes themselves, the ends and beyond them
    d[:18], c[:16], h[:31] = s.axes[0], s.axes[1], s.axes[2]
    d[18:21], c[18:21], h[40:43] = [0.0, 25.0, 1e9], [0.0, 10.0, 1e9], [-np.pi, np.pi, 0.0]
    got = s.lookup(d, c, h)
    want = np_lookup(s, d, c, h)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    two_d = s.lookup(d[:12].reshape(3, 4), c[:12].reshape(3, 4), h[:12].reshape(3, 4))
    np.testing.assert_array_equal(two_d[0], want[0][:12].reshape(3, 4))
    with pytest.raises(ValueError, match="NaN"):
        s.lookup(np.array([np.nan]), np.array([1.0]), np.array([0.0]))


def test_moving_obstacle_interpolation_matches_np_interp_exactly():
    from fcdapf_mav.planner.obstacles import _interp

    for _ in range(500):
        n = int(RNG.integers(2, 6))
        legs = RNG.choice([0.0, 1.0, 2.5, 7.3], n - 1) * RNG.random(n - 1)  # zero-length legs too
        xp = np.cumsum(np.concatenate([[0.0], legs]))
        fp = RNG.uniform(-50, 50, n)
        for x in [*RNG.uniform(-1, xp[-1] + 1, 10), *xp]:
            assert _interp(float(x), xp.tolist(), fp.tolist()) == float(np.interp(x, xp, fp))


def test_window_geometry_matches_the_numpy_context_exactly():
    from fcdapf_mav.planner.algorithms.window import WINDOW_OFFSETS, neighbours
    from fcdapf_mav.planner.geometry import clamp, norm

    origin, cell_m, shape = np.array([-3.0, 2.5]), 1.25, (40, 32)
    stack = RNG.random((2, *shape)) < 0.3
    set_id = np.array([0, 1, 0, 1, 1, 0], dtype=np.intp)
    pos = RNG.uniform([-10.0, -5.0], [60.0, 50.0], (6, 2))  # some off the map: clipped
    pos[0] = origin  # on a cell corner
    goals = RNG.uniform(0.0, 40.0, (6, 2))
    nb, _ = neighbours(pos, 3, np.inf)
    got = kernels.window_geometry(pos, origin, cell_m, WINDOW_OFFSETS, stack, set_id, nb, goals)
    cell = clamp(np.floor((pos - origin) / cell_m).astype(np.intp), 0, np.array(shape) - 1)
    cells = cell[:, None, :] + WINDOW_OFFSETS[None]
    centres = origin + (cells.astype(np.float64) + 0.5) * cell_m
    on = (cells >= 0).all(axis=-1) & (cells < np.array(shape)).all(axis=-1)
    inside = np.clip(cells, 0, np.array(shape) - 1)
    occupied = stack[set_id[:, None], inside[..., 0], inside[..., 1]]
    want = (
        cell,
        cells,
        centres,
        ~on | occupied,
        norm(centres[:, :, None, :] - pos[nb][:, None, :, :]),
        norm(pos - goals),
    )
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype
        np.testing.assert_array_equal(g, w)
    assert (~on).any() and occupied.any()  # both kinds of blocked cell were exercised


@pytest.mark.parametrize("m", [0, 1, 2, 7, 8, 9, 15, 16, 17, 130, 300])
def test_window_repulsion_is_potential_repulsion_to_the_last_bit(m):
    """Sums of more than seven terms too: NumPy adds those pairwise, and so must the kernel."""
    from fcdapf_mav.planner.potential import repulsion

    n, k_cells, length = 4, 9, 2.5
    dist = RNG.uniform(0.05, 30.0, (n, k_cells, m)) * 10.0 ** RNG.uniform(-2, 2, (n, k_cells, m))
    k = RNG.uniform(-1.0, 40.0, (n, m))  # some gains <= 0: no term
    mask = RNG.random((n, m)) < 0.8
    if m:
        dist[0, 0, 0] = 0.0  # on the surface: inf
        dist[2, 3, m - 1] = -0.5  # inside: inf
        k[1, 0] = 0.0
    got = kernels.window_repulsion(dist, k, length, mask)
    want = repulsion(dist, k[:, None, :], length, mask[:, None, :])
    np.testing.assert_array_equal(got, want)
    shared = RNG.uniform(0.0, 40.0, m)  # one gain per obstacle, as the planner passes it
    got = kernels.window_repulsion(dist, np.broadcast_to(shared, (n, m)), length, mask)
    np.testing.assert_array_equal(got, repulsion(dist, shared, length, mask[:, None, :]))
    if m >= 8:
        assert np.isfinite(want).any()  # the comparison is about finite sums, not only inf


def test_nearest_neighbours_and_max_abs_match_numpy_exactly():
    from fcdapf_mav.planner.algorithms.window import neighbours

    pos = RNG.uniform(-30, 30, (12, 2))
    pos[5] = pos[2]  # a tie: the stable order keeps index order
    for j, radius in ((3, 15.0), (11, np.inf), (1, 0.0)):
        n = pos.shape[0]
        d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(axis=-1)
        d2[np.arange(n), np.arange(n)] = np.inf
        order = np.argsort(d2, axis=1, kind="stable")[:, :j]
        mask = d2[np.arange(n)[:, None], order] <= radius * radius
        got_order, got_mask = kernels.nearest_neighbours(pos, j, radius)
        np.testing.assert_array_equal(got_order, order)
        np.testing.assert_array_equal(got_mask, mask)
        np.testing.assert_array_equal(neighbours(pos, j, radius)[0], order)  # the planner's call
    v = RNG.uniform(-3, 3, (5, 3))
    assert kernels.max_abs(v) == np.abs(v).max()
    v[2, 1] = np.nan
    assert np.isnan(kernels.max_abs(v))


def py_wall_follow(walling, cell, free, dir_free, goal_dir, offsets, st, origin, cell_m):
    """FCDAPF's escape loop as it was written in Python (adjust_targets + _decide), on a dict
    of state arrays: the reference of ``kernels.wall_follow``."""
    approach, follow, centre, local_min, escaping = 1, 2, 8, 2, 3
    mode, lost, dirs, hand = st["mode"], st["lost"], st["dirs"], st["hand"]
    for i in walling:
        wall_cell = st["wall_cell"][i]
        cheb = np.abs(cell[i] - wall_cell).max()
        off = wall_cell - cell[i]
        k_off = np.flatnonzero(np.all(offsets == off, axis=1))
        blocked_target = cheb == 1 and not free[i, int(k_off[0])]
        if wall_cell[0] < 0 or cheb != 1 or blocked_target:
            if mode[i] == follow and dir_free[i].all():
                lost[i] += 1
                if lost[i] > 8:
                    mode[i] = approach
            else:
                lost[i] = 0
            k = centre
            if mode[i] == approach and dir_free[i, goal_dir[i]]:
                dirs[i] = goal_dir[i]
                k = int(goal_dir[i])
            else:
                if mode[i] == approach:
                    mode[i] = follow
                    dirs[i] = (goal_dir[i] + 2 * hand[i]) % 8
                s, h = int(hand[i]), int(dirs[i])
                for dk in (-2 * s, -s, 0, s, 2 * s, 3 * s, 4 * s):
                    if dir_free[i, (h + dk) % 8]:
                        dirs[i] = (h + dk) % 8
                        k = (h + dk) % 8
                        break
            st["wall_cell"][i] = cell[i] + offsets[k]
        same = np.all(st["wall_cell"][i] == cell[i])
        st["status"][i] = local_min if same else escaping
        st["target"][i] = origin + (st["wall_cell"][i].astype(np.float64) + 0.5) * cell_m


def test_wall_follow_matches_the_python_escape_exactly():
    from fcdapf_mav.planner.algorithms.fcdapf import _WALL_CODES
    from fcdapf_mav.planner.algorithms.window import WINDOW_OFFSETS

    assert _WALL_CODES.tolist() == [1, 2, 8, 2, 3]  # the reference's codes
    n = 300
    origin, cell_m = np.array([-3.25, 7.5]), 0.7
    for _ in range(20):
        cell = RNG.integers(0, 40, (n, 2)).astype(np.intp)
        free = RNG.random((n, 9)) < 0.7
        free[RNG.random(n) < 0.1, :8] = True  # some in the open: the "lost" counter runs
        dir_free = free[:, :8].copy()
        goal_dir = RNG.integers(0, 8, n).astype(np.int64)
        wall_cell = cell + WINDOW_OFFSETS[RNG.integers(0, 9, n)]
        wall_cell[RNG.random(n) < 0.2] = -1  # no wall yet
        wall_cell[RNG.random(n) < 0.1] += 3  # a wall cell left behind
        st = {
            "mode": RNG.integers(1, 3, n).astype(np.int8),
            "lost": RNG.integers(0, 10, n).astype(np.int64),
            "dirs": RNG.integers(0, 8, n).astype(np.int64),
            "hand": RNG.choice([-1, 1], n).astype(np.int64),
            "wall_cell": wall_cell,
            "status": np.zeros(n, dtype=np.int8),
            "target": np.zeros((n, 2)),
        }
        ref = {k: v.copy() for k, v in st.items()}
        walling = np.flatnonzero(RNG.random(n) < 0.6)
        args = (walling, cell, free, dir_free, goal_dir, WINDOW_OFFSETS)
        kernels.wall_follow(
            *args,
            st["mode"],
            st["lost"],
            st["dirs"],
            st["hand"],
            st["wall_cell"],
            st["status"],
            st["target"],
            origin,
            cell_m,
            _WALL_CODES,
        )
        py_wall_follow(*args, ref, origin, cell_m)
        for key in st:
            np.testing.assert_array_equal(st[key], ref[key], err_msg=key)
        assert (st["status"][walling] > 0).all()  # every escaping vehicle got a target

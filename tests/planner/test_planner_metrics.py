"""Metrics: the lower bound (visibility graph), formation times, collision counting."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fcdapf_mav.planner.geodesic import geodesic_distance
from fcdapf_mav.planner.metrics import compute_metrics, formation_times, lower_bound
from fcdapf_mav.planner.obstacles import CircleObstacle, ObstacleSet, PolygonObstacle
from fcdapf_mav.planner.scenario import load_scenario, scenario_from_mapping
from fcdapf_mav.planner.sim import SimResult
from fcdapf_mav.planner.visibility import rest_to_rest_time_s, shortest_path_lengths


def test_rest_to_rest_time() -> None:
    # 100 m at 5 m/s, 3 m/s^2: 20 s cruise + 5/3 s for the two ramps.
    assert rest_to_rest_time_s(100.0, 5.0, 3.0) == pytest.approx(20.0 + 5.0 / 3.0)
    # 3 m never reaches 5 m/s (needs 25/3 m): triangle profile 2 sqrt(L / a).
    assert rest_to_rest_time_s(3.0, 5.0, 3.0) == pytest.approx(2.0)


def test_visibility_bound_around_a_disc_is_the_analytic_length() -> None:
    obs = ObstacleSet.of([CircleObstacle((0.0, 0.0), 5.0)])
    length = shortest_path_lengths(obs, 1.0, np.array([[-20.0, 0.0]]), np.array([[20.0, 0.0]]))
    r, d = 6.0, 20.0
    exact = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    assert length[0] <= exact
    assert length[0] == pytest.approx(exact, rel=2e-3)


def test_visibility_bound_is_below_and_close_to_a_fine_grid_path(missions_dir) -> None:
    sc = load_scenario(missions_dir / "exp2_static4.yaml")
    bound, lengths = lower_bound(sc)
    # Fine grid (0.25 m) shortest path through cells outside the inflated obstacles.
    n = 400
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    centres = (np.stack([ii, jj], axis=-1) + 0.5) * 0.25
    free = (sc.world.static.signed_distance(centres) - 1.5).min(axis=-1) >= 0.25 * math.sqrt(0.5)
    for i in range(sc.n):
        start = (sc.starts_ne_m[i] / 0.25).astype(int)
        goal = (sc.goals_ne_m[i] / 0.25).astype(int)
        grid_len = geodesic_distance(free, tuple(goal), 0.25)[tuple(start)]
        assert lengths[i] <= grid_len
        assert grid_len <= lengths[i] * 1.04
    # arrived = within the 1 m tolerance of the slot
    assert bound == pytest.approx(rest_to_rest_time_s(lengths.max() - 1.0, 5.0, 3.0))


def test_polygon_bound_and_polygons_overlapping() -> None:
    box = PolygonObstacle(((-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)))
    obs = ObstacleSet.of([box])
    length = shortest_path_lengths(obs, 0.0, np.array([[-20.0, 0.0]]), np.array([[20.0, 0.0]]))
    assert length[0] == pytest.approx(2 * math.hypot(15.0, 5.0) + 10.0)
    two = ObstacleSet.of([CircleObstacle((0.0, 0.0), 5.0), CircleObstacle((0.0, 8.0), 5.0)])
    one_way = shortest_path_lengths(two, 0.0, np.array([[-20.0, 4.0]]), np.array([[20.0, 4.0]]))
    assert one_way[0] > 40.0  # the overlapping pair is a single wall, never crossed


def _fake_result(sc, pos_ne: np.ndarray, dt: float = 0.1) -> SimResult:
    t = np.arange(pos_ne.shape[0]) * dt
    vel = np.gradient(pos_ne, dt, axis=0)
    pos = np.concatenate([pos_ne, np.full((*pos_ne.shape[:2], 1), -10.0)], axis=2)
    return SimResult(
        scenario=sc,
        algorithm="fake",
        t_s=t,
        pos_ned_m=pos,
        vel_ned_m_s=np.concatenate([vel, np.zeros((*vel.shape[:2], 1))], axis=2),
        status=np.zeros(pos.shape[:2], np.int8),
        overridden=np.zeros(pos.shape[:2], bool),
        moving_ne_m=np.zeros((len(t), 0, 2)),
        exit="formed",
        ticks=len(t),
        wall_time_s=0.0,
        escapes=None,
        energy_j=None,
    )


def test_formation_times_first_and_final_interval() -> None:
    doc = {
        "name": "m",
        "map": {"size_cells": [50, 50]},
        "obstacles": {"static": [{"type": "circle", "centre_cells": [40, 40], "radius_cells": 2}]},
        "vehicles": [
            {"name": "a", "role": "leader", "start_cells": [0.5, 0.5], "goal_cells": [10, 10]},
            {"name": "b", "role": "follower", "start_cells": [20, 0.5], "goal_cells": [20, 10]},
        ],
        "metrics": {"tolerance_m": 1.0, "settle_speed_m_s": 0.3, "dwell_s": 1.0},
    }
    sc = scenario_from_mapping(doc)
    goals = sc.goals_ne_m
    away = goals + np.array([5.0, 0.0])
    # 0-2 s away, 2-5 s formed, 5-5.5 s broken, 5.5-9 s formed (to the end).
    seq = [away] * 20 + [goals] * 30 + [away] * 5 + [goals] * 36
    res = _fake_result(sc, np.array(seq))
    first, final = formation_times(res)
    assert first == pytest.approx(2.1, abs=0.11)  # gradient smears one sample at each edge
    assert final == pytest.approx(5.6, abs=0.11)
    m = compute_metrics(res)
    assert m.formed and m.settled_s == final
    assert m.ratio == pytest.approx(final / m.bound_s)
    # Paths: 3 jumps of 5 m per vehicle.
    np.testing.assert_allclose(m.path_length_m, [15.0, 15.0])
    assert m.vehicle_collisions == 0 and m.obstacle_collisions == 0
    # A run that ends broken has no stable formation.
    short = _fake_result(sc, np.array(seq[:52]))
    assert math.isnan(formation_times(short)[1])


def test_collision_events_are_counted_once_per_contact() -> None:
    doc = {
        "name": "c",
        "map": {"size_cells": [50, 50], "vehicle_radius_m": 0.5},
        "obstacles": {"static": [{"type": "circle", "centre_cells": [40, 40], "radius_cells": 2}]},
        "vehicles": [
            {"name": "a", "role": "leader", "start_cells": [10, 10], "goal_cells": [10, 20]},
            {"name": "b", "role": "follower", "start_cells": [20, 10], "goal_cells": [20, 20]},
        ],
    }
    sc = scenario_from_mapping(doc)
    a = np.array([10.0, 10.0])
    far, touch = np.array([10.0, 20.0]), np.array([10.0, 10.8])
    inside = np.array([40.0, 41.9])  # 0.1 m from the disc's surface
    seq = (
        [[a, far]] * 5 + [[a, touch]] * 3 + [[a, far]] * 2 + [[a, touch]] * 2 + [[inside, far]] * 2
    )
    m = compute_metrics(_fake_result(sc, np.array(seq)))
    assert m.vehicle_collisions == 2
    assert m.obstacle_collisions == 1
    assert m.min_vehicle_separation_m == pytest.approx(0.8)
    assert m.min_obstacle_clearance_m == pytest.approx(-0.1)
    assert replace(m, vehicle_collisions=0).vehicle_collisions == 0


def _brute_force_lengths(obs, inflate_m, starts, goals) -> np.ndarray:
    """The full visibility graph (every vertex pair), the reference for the tangent-edge graph."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from fcdapf_mav.planner.visibility import (
        _halfplanes,
        inscribed_polygons,
        segments_blocked,
    )

    polys = inscribed_polygons(obs, inflate_m, n_circle=24)
    normals, offsets, valid = _halfplanes(polys)
    verts = np.vstack(polys)
    side = np.einsum("pek,vk->vpe", normals, verts) - offsets[None]
    verts = verts[~np.any(np.all(np.where(valid[None], side < -1e-6, True), axis=-1), axis=-1)]
    out = []
    for s, g in zip(starts, goals, strict=True):
        nodes = np.vstack([s, g, verts])
        ii, jj = np.triu_indices(len(nodes), k=1)
        ok = ~segments_blocked(nodes[ii], nodes[jj], normals, offsets, valid)
        w = np.linalg.norm(nodes[ii[ok]] - nodes[jj[ok]], axis=1)
        graph = csr_matrix((w, (ii[ok], jj[ok])), shape=(len(nodes), len(nodes)))
        out.append(dijkstra(graph, directed=False, indices=0)[1])
    return np.array(out)


def test_tangent_edge_graph_equals_the_full_visibility_graph() -> None:
    rng = np.random.default_rng(4)
    detours = 0
    for _ in range(8):
        obs = []
        for _ in range(int(rng.integers(2, 6))):
            c = tuple(rng.uniform(0, 50, 2))
            if rng.random() < 0.5:
                obs.append(CircleObstacle(c, float(rng.uniform(2, 7))))
            else:
                h, a = rng.uniform(1, 5, 2), rng.uniform(0, math.pi)
                rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
                box = np.array(c) + (np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * h) @ rot.T
                obs.append(PolygonObstacle(tuple(map(tuple, box))))
        os_ = ObstacleSet.of(obs)
        starts, goals = rng.uniform(0, 50, (3, 2)), rng.uniform(0, 50, (3, 2))
        want = _brute_force_lengths(os_, 1.5, starts, goals)
        got = shortest_path_lengths(os_, 1.5, starts, goals, n_circle=24)
        np.testing.assert_allclose(got, want, rtol=1e-12)
        detours += int(np.sum(want > np.linalg.norm(goals - starts, axis=1) + 1e-6))
    assert detours >= 5  # the comparison covered paths that bend around obstacles

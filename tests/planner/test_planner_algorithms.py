"""Algorithm registry, the tick contract, vectorised vs one-by-one, neighbour search."""

from __future__ import annotations

import numpy as np
import pytest

from fcdapf_mav.planner.algorithms import (
    PlanningAlgorithm,
    VehicleStatus,
    algorithm_class,
    available_algorithms,
    make_planner,
)
from fcdapf_mav.planner.algorithms.window import neighbours
from fcdapf_mav.planner.errors import PlannerInputError, UnknownAlgorithmError
from fcdapf_mav.planner.geodesic import geodesic_distance
from fcdapf_mav.planner.grid import GridMap, World
from fcdapf_mav.planner.obstacles import CircleObstacle, ObstacleSet

WORLD = World(
    GridMap(100, 100, 1.0),
    ObstacleSet.of([CircleObstacle((20.0, 25.0), 6.0), CircleObstacle((20.0, 80.0), 6.0)]),
    safety_radius_m=1.5,
    altitude_m=12.0,
)


def test_registry_names_and_unknown_name() -> None:
    assert set(available_algorithms()) >= {"fcd", "fcdapf", "fcdapf_geo", "fcd_escape"}
    assert algorithm_class("fcdapf").name == "fcdapf"
    with pytest.raises(UnknownAlgorithmError, match="expected one of fcd"):
        algorithm_class("apf")


@pytest.mark.parametrize("name", ["fcd", "fcdapf", "fcdapf_geo", "fcd_escape"])
def test_tick_output_contract(name: str, surface) -> None:
    goals = np.array([[40.0, 50.0], [40.0, 70.0], [50.0, 50.0]])
    pos = np.array([[10.0, 10.0], [10.0, 95.0], [95.0, 25.0]])
    planner = make_planner(name, WORLD, goals, surface=surface)
    assert isinstance(planner, PlanningAlgorithm)
    out = planner.tick(0.0, pos, np.zeros((3, 2)))
    assert out.setpoint_ned_m.shape == (3, 3)
    assert out.vel_ff_ned_m_s.shape == (3, 3)
    assert out.yaw_rad.shape == (3,)
    np.testing.assert_allclose(out.setpoint_ned_m[:, 2], -12.0)
    np.testing.assert_allclose(out.vel_ff_ned_m_s[:, 2], 0.0)
    step = np.linalg.norm(out.setpoint_ned_m[:, :2] - pos, axis=1)
    speed = np.linalg.norm(out.vel_ff_ned_m_s, axis=1)
    assert np.all(step <= 5.0 * 0.1 + 1e-9)  # at most one period at cruise speed
    assert np.all(speed <= 5.0 + 1e-9)
    assert np.all(speed > 0.5)  # everybody starts moving
    # Each vehicle heads roughly toward its goal (within 90 degrees).
    to_goal = goals - pos
    assert np.all(np.einsum("ij,ij->i", out.vel_ff_ned_m_s[:, :2], to_goal) > 0.0)
    assert out.status.tolist() == [VehicleStatus.EN_ROUTE] * 3
    assert not out.overridden.any()


def test_at_goal_status_and_hold(surface) -> None:
    goals = np.array([[40.0, 50.0]])
    planner = make_planner("fcdapf", WORLD, goals, surface=surface)
    out = planner.tick(0.0, np.array([[40.5, 50.8]]), np.zeros((1, 2)))
    assert out.status[0] == VehicleStatus.AT_GOAL
    np.testing.assert_allclose(out.setpoint_ned_m[0, :2], goals[0])
    np.testing.assert_allclose(out.vel_ff_ned_m_s[0], 0.0)


def test_bad_inputs_raise_named_errors(surface) -> None:
    planner = make_planner("fcd", WORLD, np.array([[40.0, 50.0], [60.0, 50.0]]), surface=surface)
    with pytest.raises(PlannerInputError, match=r"pos_ne_m .* \(2, 2\)"):
        planner.tick(0.0, np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(PlannerInputError, match="vel_ne_m_s"):
        planner.tick(0.0, np.ones((2, 2)), np.full((2, 2), np.nan))
    with pytest.raises(PlannerInputError, match="t_s"):
        planner.tick(float("nan"), np.ones((2, 2)), np.zeros((2, 2)))
    with pytest.raises(PlannerInputError, match="moving_ne_m"):
        planner.tick(0.0, np.ones((2, 2)), np.zeros((2, 2)), np.zeros((1, 2)))
    with pytest.raises(PlannerInputError, match="inside the map"):
        make_planner("fcd", WORLD, np.array([[140.0, 50.0]]), surface=surface)


def test_far_apart_vehicles_are_planned_as_if_alone(surface) -> None:
    """Batched == one-by-one for FCD when no vehicle influences another (>10 m apart)."""
    goals = np.array([[60.0, 10.0], [60.0, 90.0], [90.0, 50.0]])
    pos = np.array([[45.0, 12.0], [40.0, 88.0], [70.0, 48.0]])
    vel = np.array([[1.0, 0.0], [0.5, 0.5], [2.0, -1.0]])
    batch = make_planner("fcd", WORLD, goals, surface=surface)
    singles = [make_planner("fcd", WORLD, goals[i : i + 1], surface=surface) for i in range(3)]
    for k in range(5):
        out = batch.tick(0.1 * k, pos, vel)
        for i, single in enumerate(singles):
            one = single.tick(0.1 * k, pos[i : i + 1], vel[i : i + 1])
            np.testing.assert_allclose(out.setpoint_ned_m[i], one.setpoint_ned_m[0], atol=1e-12)
            np.testing.assert_allclose(out.vel_ff_ned_m_s[i], one.vel_ff_ned_m_s[0], atol=1e-12)
        pos = out.setpoint_ned_m[:, :2]


def test_kdtree_and_matrix_neighbours_agree() -> None:
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 200, (120, 2))
    for k_max, radius in [(8, np.inf), (5, 30.0), (200, 25.0)]:
        idx_m, mask_m = neighbours(pos, k_max, radius, use_tree=False)
        idx_t, mask_t = neighbours(pos, k_max, radius, use_tree=True)
        np.testing.assert_array_equal(mask_m, mask_t)
        d_m = np.where(mask_m, np.linalg.norm(pos[idx_m] - pos[:, None], axis=-1), 0.0)
        d_t = np.where(mask_t, np.linalg.norm(pos[idx_t] - pos[:, None], axis=-1), 0.0)
        np.testing.assert_allclose(d_m, d_t)
        assert not np.any((idx_m == np.arange(120)[:, None]) & mask_m)


def test_geodesic_field_open_and_around_a_wall() -> None:
    free = np.ones((60, 60), dtype=bool)
    d = geodesic_distance(free, (0, 0), 0.5)
    assert d[0, 0] == 0.0
    assert d[0, 59] == pytest.approx(59 * 0.5)
    assert d[59, 59] == pytest.approx(59 * np.sqrt(2) * 0.5)
    # 16 neighbours: within 2.7 % of the Euclidean distance everywhere.
    i, j = np.meshgrid(np.arange(60), np.arange(60), indexing="ij")
    euclid = np.hypot(i, j) * 0.5
    ratio = d[euclid > 0] / euclid[euclid > 0]
    assert ratio.min() >= 1.0 - 1e-12
    assert ratio.max() <= 1.028
    wall = free.copy()
    wall[30, :55] = False
    d2 = geodesic_distance(wall, (0, 0), 1.0)
    assert d2[59, 0] > 2 * 55 - 5  # must go around the wall's end at column 55
    assert np.isinf(
        geodesic_distance(np.pad(np.zeros((3, 3), bool), 1, constant_values=True), (0, 0), 1.0)[
            2, 2
        ]
    )

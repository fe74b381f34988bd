"""The final safety check: no setpoint off the map, in a known occupied cell or in a moving disc."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fcdapf_mav.planner.algorithms import make_planner
from fcdapf_mav.planner.grid import GridMap, World
from fcdapf_mav.planner.obstacles import (
    CircleObstacle,
    MovingObstacle,
    MovingObstacleSet,
    ObstacleSet,
    PolygonObstacle,
)

ALGORITHMS = ("fcd", "fcdapf", "fcdapf_geo", "fcd_escape")
GRID = GridMap(60, 80, 1.0)
STATIC = ObstacleSet.of(
    [
        CircleObstacle((20.0, 20.0), 6.0),
        PolygonObstacle(((35.0, 40.0), (50.0, 40.0), (50.0, 44.0), (35.0, 44.0))),
        CircleObstacle((0.0, 80.0), 8.0),  # in a corner, partly off the map
    ]
)
MOVING = MovingObstacleSet((MovingObstacle(((30.0, 70.0), (30.0, 5.0)), 2.5, 3.0),))
GOALS = np.array([[50.0, 10.0], [10.0, 60.0], [55.0, 70.0]])
_clock = itertools.count()


def _world(sensor_range_m: float) -> World:
    return World(GRID, STATIC, MOVING, safety_radius_m=1.5, sensor_range_m=sensor_range_m)


@pytest.fixture(scope="module")
def planners(surface) -> dict[tuple[str, float], object]:
    return {
        (name, rng): make_planner(name, _world(rng), GOALS, surface=surface)
        for name in ALGORITHMS
        for rng in (np.inf, 8.0)
    }


coord = st.tuples(st.floats(0.0, 60.0), st.floats(0.0, 80.0))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    positions=st.lists(coord, min_size=3, max_size=3),
    velocities=st.lists(st.tuples(st.floats(-12, 12), st.floats(-12, 12)), min_size=3, max_size=3),
    moving=st.one_of(st.none(), coord),
)
def test_setpoints_are_always_safe(planners, positions, velocities, moving) -> None:
    pos = np.array(positions)
    vel = np.array(velocities)
    mov = None if moving is None else np.array([moving])
    r_infl = 3.0 + 1.5
    t = 0.1 * next(_clock)
    for (_, sensor), planner in planners.items():
        out = planner.tick(t, pos, vel, mov)
        sp = out.setpoint_ned_m[:, :2]
        assert np.all(GRID.contains(sp)), sp
        cells = GRID.cell_of(sp)
        assert np.all(GRID.in_bounds(cells))
        for i in range(3):
            occ = planner.known.occupancy(i)
            assert not occ[cells[i, 0], cells[i, 1]], (i, sp[i])
            sees = mov is not None and (np.linalg.norm(pos[i] - mov[0]) - 3.0 <= sensor)
            if sees:
                assert np.linalg.norm(sp[i] - mov[0]) >= r_infl - 1e-9
        # Setpoints are local: within reach of the nearest free cell centre.
        for i in range(3):
            reach = _nearest_free_distance(planner, i, pos[i], mov, sensor)
            assert np.linalg.norm(sp[i] - pos[i]) <= max(reach, 1.0) + 1.5, (i, pos[i], sp[i])
        # Where the map is fully known the setpoint is also outside every true inflated obstacle.
        if np.isinf(sensor):
            assert (STATIC.signed_distance(sp) - 1.5).min() >= 0.0
        assert np.all(np.isfinite(out.vel_ff_ned_m_s)) and np.all(np.isfinite(out.yaw_rad))


def _nearest_free_distance(planner, i: int, p: np.ndarray, mov, sensor: float) -> float:
    """Distance (m) from ``p`` to the nearest cell centre free for vehicle ``i``."""
    centres = GRID.centres()[~planner.known.occupancy(i)]
    if mov is not None and np.linalg.norm(p - mov[0]) - 3.0 <= sensor:
        centres = centres[np.linalg.norm(centres - mov[0], axis=1) >= 4.5 + 0.71]
    return float(np.linalg.norm(centres - p, axis=1).min())


def test_a_vehicle_inside_an_obstacle_is_sent_out_of_it(planners) -> None:
    planner = planners[("fcdapf", np.inf)]
    pos = np.array([[20.0, 20.0], [42.0, 45.0], [30.0, 70.0]])  # in a disc, a box, a moving disc
    out = planner.tick(1e6, pos, np.zeros((3, 2)), np.array([[30.0, 70.0]]))
    sp = out.setpoint_ned_m[:, :2]
    assert (STATIC.signed_distance(sp) - 1.5).min() >= 0.0
    assert np.linalg.norm(sp[2] - [30.0, 70.0]) >= 4.5
    # The nearest free cell: the disc's setpoint lies just outside the inflated radius (7.5 m).
    assert np.linalg.norm(sp[0] - [20.0, 20.0]) < 7.5 + 2.0


def test_unknown_obstacle_does_not_constrain_until_sensed(surface) -> None:
    world = World(
        GRID,
        ObstacleSet.of([CircleObstacle((30.0, 40.0), 5.0)]),
        safety_radius_m=1.5,
        sensor_range_m=5.0,
    )
    planner = make_planner("fcd", world, np.array([[30.5, 60.5]]), surface=surface)
    out = planner.tick(0.0, np.array([[30.5, 20.5]]), np.zeros((1, 2)))  # a cell centre
    assert not planner.known.known.any()
    np.testing.assert_allclose(out.vel_ff_ned_m_s[0, 0], 0.0, atol=1e-9)  # straight east
    assert out.vel_ff_ned_m_s[0, 1] > 4.0
    planner.tick(0.1, np.array([[30.5, 31.0]]), np.zeros((1, 2)))  # 4 m from the surface
    assert planner.known.known.all()

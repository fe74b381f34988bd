"""Signed distances, grid conversions, occupancy and per-vehicle known maps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.geometry import (
    circle_signed_distance,
    convex_polygons_signed_distance,
    orient_positive,
    segment_distance,
)
from fcdapf_mav.planner.grid import GridMap, KnownMaps, PaperFrame, World, rasterise
from fcdapf_mav.planner.obstacles import (
    CircleObstacle,
    MovingObstacle,
    ObstacleSet,
    PolygonObstacle,
)


def test_circle_signed_distance_inside_outside() -> None:
    pts = np.array([[0.0, 0.0], [3.0, 4.0], [10.0, 0.0]])
    sd = circle_signed_distance(pts, np.array([[0.0, 0.0]]), np.array([5.0]))
    np.testing.assert_allclose(sd[:, 0], [-5.0, 0.0, 5.0])


def test_segment_distance_projection_and_endpoints() -> None:
    a = np.array([[0.0, 0.0]])
    b = np.array([[10.0, 0.0]])
    pts = np.array([[5.0, 3.0], [-4.0, 3.0], [13.0, -4.0]])
    np.testing.assert_allclose(segment_distance(pts, a, b)[:, 0], [3.0, 5.0, 5.0])


def test_square_signed_distance_faces_vertices_inside_any_orientation() -> None:
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    pts = np.array([[2.0, 2.0], [2.0, 5.0], [7.0, 8.0], [1.0, 2.0], [4.0, 2.0]])
    expected = [-2.0, 1.0, 5.0, -1.0, 0.0]
    for verts in (square, square[::-1]):
        v = orient_positive(verts)[None]
        sd = convex_polygons_signed_distance(pts, v, np.ones((1, 4), dtype=bool))
        np.testing.assert_allclose(sd[:, 0], expected, atol=1e-12)


def test_obstacle_set_keeps_input_order_with_padded_polygons() -> None:
    obs = ObstacleSet.of(
        [
            PolygonObstacle(((0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0))),
            CircleObstacle((10.0, 10.0), 1.0),
            PolygonObstacle(((20.0, 0.0), (22.0, 0.0), (21.0, 2.0))),
        ]
    )
    sd = obs.signed_distance(np.array([[1.0, 1.0], [10.0, 12.0]]))
    assert sd.shape == (2, 3)
    assert sd[0, 0] == pytest.approx(-1.0)
    assert sd[1, 1] == pytest.approx(1.0)
    # Point (10, 12) to the triangle: nearest is its apex (21, 2) -> hypot(11, 10).
    assert sd[1, 2] == pytest.approx(math.hypot(11.0, 10.0))


def test_non_convex_polygon_is_rejected_with_a_clear_message() -> None:
    with pytest.raises(PlannerInputError, match="convex"):
        PolygonObstacle(((0.0, 0.0), (4.0, 0.0), (1.0, 1.0), (0.0, 4.0)))


def test_paper_frame_maps_x_east_y_north() -> None:
    frame = PaperFrame(m_per_cell=2.0, origin_ne_m=(100.0, -50.0))
    ne = frame.to_ne(np.array([25.0, 20.0]))
    np.testing.assert_allclose(ne, [100.0 + 40.0, -50.0 + 50.0])
    np.testing.assert_allclose(frame.from_ne(ne), [25.0, 20.0])


def test_grid_cell_and_centre_round_trip() -> None:
    grid = GridMap(100, 80, 0.5, (10.0, 20.0))
    pts = np.array([[10.0, 20.0], [10.26, 20.74], [59.99, 59.99]])
    cells = grid.cell_of(pts)
    np.testing.assert_array_equal(cells, [[0, 0], [0, 1], [99, 79]])
    np.testing.assert_allclose(grid.centre_of(cells[1]), [10.25, 20.75])
    assert grid.in_bounds(np.array([[100, 0], [0, -1], [99, 79]])).tolist() == [False, False, True]


def test_rasterised_free_cells_are_entirely_outside_the_inflated_obstacle() -> None:
    grid = GridMap(40, 40, 1.0)
    obs = ObstacleSet.of(
        [
            CircleObstacle((20.0, 20.0), 5.0),
            PolygonObstacle(((2.0, 2.0), (9.0, 3.0), (4.0, 10.0))),
        ]
    )
    inflate = 1.5
    occ = np.zeros(grid.shape, dtype=bool)
    for sl_n, sl_e, mask in rasterise(grid, obs, inflate):
        occ[sl_n, sl_e] |= mask
    # Sample 5 x 5 points inside every free cell: none may be inside an inflated obstacle.
    offs = (np.arange(5) + 0.5) / 5 - 0.5
    on, oe = np.meshgrid(offs, offs, indexing="ij")
    sub = np.stack([on.ravel(), oe.ravel()], axis=1)
    free_centres = grid.centres()[~occ]
    pts = free_centres[:, None, :] + sub[None]
    assert obs.signed_distance(pts).min() - inflate >= 0.0
    # ... and the occupancy is not wildly conservative: 2 cells outside the disc are free.
    assert not occ[20, 20 + 5 + 2 + 2]
    assert occ[20, 20]
    assert occ.sum() > 0


def test_known_maps_sense_obstacles_within_range_and_remember_them() -> None:
    grid = GridMap(50, 50, 1.0)
    obs = ObstacleSet.of([CircleObstacle((25.0, 25.0), 3.0), CircleObstacle((5.0, 45.0), 2.0)])
    world = World(grid, obs, safety_radius_m=1.0, sensor_range_m=5.0)
    known = KnownMaps(world, 2)
    assert not known.known.any()
    assert not known.occupied(np.array([[[25, 25]], [[25, 25]]])).any()
    # Vehicle 0 at 7.5 m from the first disc's surface sees nothing; at 4.9 m it senses it.
    changed = known.update(np.array([[25.0, 35.5], [45.0, 5.0]]))
    assert not changed.any()
    changed = known.update(np.array([[25.0, 32.9], [45.0, 5.0]]))
    assert changed.tolist() == [True, False]
    assert known.known.tolist() == [[True, False], [False, False]]
    occ = known.occupied(np.array([[[25, 25]], [[25, 25]]]))
    assert occ[:, 0].tolist() == [True, False]
    # Moving away does not forget; the same known set shares one layer.
    known.update(np.array([[45.0, 45.0], [25.0, 32.9]]))
    assert known.known.tolist() == [[True, False], [True, False]]
    assert known.layer_key(0) == known.layer_key(1)


def test_moving_obstacle_position_velocity_and_finish() -> None:
    mo = MovingObstacle(((90.0, 50.0), (10.0, 50.0)), speed_m_s=2.5, radius_m=3.0, start_time_s=2.0)
    np.testing.assert_allclose(mo.position_at(0.0), [90.0, 50.0])
    np.testing.assert_allclose(mo.position_at(6.0), [80.0, 50.0])
    np.testing.assert_allclose(mo.velocity_at(6.0), [-2.5, 0.0])
    assert mo.finish_time_s == pytest.approx(34.0)
    np.testing.assert_allclose(mo.position_at(100.0), [10.0, 50.0])
    np.testing.assert_allclose(mo.velocity_at(100.0), [0.0, 0.0])
    loop = MovingObstacle(((0.0, 0.0), (10.0, 0.0)), speed_m_s=1.0, radius_m=1.0, loop=True)
    np.testing.assert_allclose(loop.position_at(15.0), [5.0, 0.0])
    assert math.isinf(loop.finish_time_s)

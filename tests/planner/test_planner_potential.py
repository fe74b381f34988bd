"""Potential maps (Fig. 4 / Fig. 5): hand-computed cells, the 300 cap, window == full map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav.planner.algorithms import make_planner
from fcdapf_mav.planner.grid import GridMap, PaperFrame, World
from fcdapf_mav.planner.obstacles import (
    CircleObstacle,
    MovingObstacle,
    MovingObstacleSet,
    ObstacleSet,
)
from fcdapf_mav.planner.potential import PotentialParams, potential_map, repulsion

FRAME = PaperFrame(m_per_cell=1.0)


def _paper_s(i: float, j: float, x: float, y: float) -> float:
    """The paper's distance term sqrt((I/10 - x/10)^2 + (J/10 - y/10)^2) (Fig. 4/5)."""
    return math.sqrt((i / 10 - x / 10) ** 2 + (j / 10 - y / 10) ** 2)


@pytest.fixture(scope="module")
def world() -> World:
    obstacle = CircleObstacle(tuple(FRAME.to_ne(np.array([75.0, 40.0]))), 3.0)
    return World(GridMap(100, 100, 1.0), ObstacleSet.of([obstacle]), safety_radius_m=1.5)


def test_fcdapf_cell_value_matches_the_papers_formula(world: World) -> None:
    params = PotentialParams(k_att=1.0, k_vehicle=0.2, k_obstacle=0.2)
    goal = FRAME.to_ne(np.array([50.0, 50.0]))
    other = FRAME.to_ne(np.array([60.5, 30.5]))
    occ = world.static_occupancy()
    u = potential_map(world, occ, goal, params, weighted=True, others_ne_m=other[None])
    # Cell (i_north=40, j_east=60): centre at paper (x, y) = (60.5, 40.5).
    x, y = 60.5, 40.5
    s_goal = _paper_s(x, y, 50.0, 50.0)  # attraction S_G
    s_veh = _paper_s(x, y, 60.5, 30.5)  # 1.0 (10 cells)
    # Obstacle: paper distance to the centre (75, 40) less radius + safety, in paper units.
    s_obs = _paper_s(x, y, 75.0, 40.0) - (3.0 + 1.5) / 10
    expected = 1.0 * s_goal + 0.2 / s_veh + 0.2 / s_obs
    assert s_goal == pytest.approx(1.4159802258506295)
    assert expected == pytest.approx(1.4159802258506295 + 0.2 + 0.2 / (1.4517 - 0.45), rel=1e-4)
    assert u[40, 60] == pytest.approx(expected, rel=1e-12)


def test_fcd_map_is_attraction_with_obstacles_at_the_cap(world: World) -> None:
    params = PotentialParams()
    goal = FRAME.to_ne(np.array([50.0, 50.0]))
    occ = world.static_occupancy()
    u = potential_map(world, occ, goal, params, weighted=False)
    assert u[40, 60] == pytest.approx(_paper_s(60.5, 40.5, 50.0, 50.0))
    assert u[49, 49] == pytest.approx(_paper_s(49.5, 49.5, 50.0, 50.0))  # 0.0707...
    assert u[40, 75] == 300.0  # obstacle centre
    assert np.all(u[occ] == 300.0)
    assert u.max() == 300.0
    assert u[~occ].max() < 8.0  # farthest corner is ~7.1 paper units away


def test_cap_at_300_next_to_a_strongly_repelling_vehicle(world: World) -> None:
    params = PotentialParams(k_vehicle=30.0)
    goal = FRAME.to_ne(np.array([50.0, 50.0]))
    other = np.array([[20.5, 20.5]])  # exactly on the centre of cell (20, 20)
    u = potential_map(
        world, world.static_occupancy(), goal, params, weighted=True, others_ne_m=other
    )
    assert u[20, 20] == 300.0  # distance 0 -> infinite -> cap
    assert u[20, 21] == 300.0  # 30 * 10 / 1 = 300 + attraction > 300 -> cap
    # Two cells away the repulsion is 30 * 10 / 2 = 150, below the cap (plus attraction and the
    # default k_o = 0.2 of the obstacle 51.5 paper units away).
    s_obs = _paper_s(22.5, 20.5, 75.0, 40.0) - 0.45
    expected = 150.0 + _paper_s(22.5, 20.5, 50.0, 50.0) + 0.2 / s_obs
    assert u[20, 22] == pytest.approx(expected)
    custom = potential_map(
        world,
        world.static_occupancy(),
        goal,
        PotentialParams(k_vehicle=30.0, cap=100.0),
        weighted=True,
        others_ne_m=other,
    )
    assert custom[20, 22] == 100.0


def test_repulsion_masks_and_infinite_inside() -> None:
    d = np.array([[10.0, 0.0, 5.0], [-1.0, 2.0, 4.0]])
    out = repulsion(d, np.array([1.0, 1.0, 2.0]), 10.0, mask=np.array([[True, False, True]] * 2))
    assert out[0] == pytest.approx(1.0 + 4.0)
    assert math.isinf(out[1])


@pytest.mark.parametrize("algorithm", ["fcdapf", "fcd"])
def test_window_evaluation_equals_the_full_map(world: World, algorithm: str, surface) -> None:
    moving = MovingObstacleSet((MovingObstacle(((60.0, 20.0),), 1.0, 2.0),))
    w = World(world.grid, world.static, moving, safety_radius_m=world.safety_radius_m)
    goals = np.array([[50.0, 50.0], [30.0, 70.0], [80.0, 20.0]])
    pos = np.array([[38.2, 61.7], [45.0, 52.0], [55.0, 25.0]])
    planner = make_planner(algorithm, w, goals, surface=surface)
    moving_pos = np.array([[60.0, 20.0]])
    ctx = planner._context(0.0, pos, np.zeros((3, 2)), moving_pos)
    window = planner.window_potential(ctx)
    occ = w.static_occupancy()
    for i in range(3):
        full = potential_map(
            w,
            occ,
            goals[i],
            planner.params.potential,
            weighted=algorithm == "fcdapf",
            others_ne_m=np.delete(pos, i, axis=0),
            moving_ne_m=moving_pos,
        )
        cells = ctx.cells[i]
        free = ~ctx.blocked[i]
        np.testing.assert_allclose(
            window[i][free], full[cells[free, 0], cells[free, 1]], rtol=1e-12
        )
    assert np.isfinite(window).all()

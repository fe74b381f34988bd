"""``fcdapf_geo``'s speed law and stall handling: each mechanism alone, then flown on the sweep
scenarios that showed the need for it (``sweeps/paper.yaml``, scenario index = the sweep's)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fcdapf_mav.planner.algorithms.fcdapf_geo as geo
from fcdapf_mav.planner.algorithms import make_planner
from fcdapf_mav.planner.algorithms.base import GridPotentialPlanner
from fcdapf_mav.planner.grid import GridMap, World
from fcdapf_mav.planner.metrics import compute_metrics
from fcdapf_mav.planner.obstacles import CircleObstacle, ObstacleSet
from fcdapf_mav.planner.scenario import scenario_from_mapping
from fcdapf_mav.planner.sim import simulate
from fcdapf_mav.sweep.generator import generate_scenario
from fcdapf_mav.sweep.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]
NO_MOVING = np.zeros((0, 2))
ONE_CIRCLE = World(
    GridMap(100, 100, 1.0),
    ObstacleSet.of([CircleObstacle((50.0, 50.0), 5.0)]),
    safety_radius_m=1.5,
    altitude_m=10.0,
)


def _planner(world: World, goals: list[list[float]], surface) -> geo.FCDAPFGeo:
    planner = make_planner("fcdapf_geo", world, np.array(goals, dtype=float), surface=surface)
    assert isinstance(planner, geo.FCDAPFGeo)
    return planner


@pytest.fixture(scope="module")
def paper_spec():
    return load_spec(ROOT / "sweeps" / "paper.yaml")


def _fly_sweep_scenario(spec, index: int, surface):
    gen = generate_scenario(spec.generator, spec.sim, spec.seed, index)
    res = simulate(gen.scenario(), "fcdapf_geo", surface=surface)
    return res, compute_metrics(res, (gen.bound_s, np.asarray(gen.shortest_path_m)))


def test_arrival_profile_brakes_to_a_crawl_inside_the_tolerance() -> None:
    d = np.linspace(0.0, 30.0, 3001)
    v = geo._arrival_profile(d, np.zeros_like(d))
    assert v[0] == 0.0
    assert np.all(np.diff(v) >= 0.0)  # never faster closer to the goal
    inside = d <= geo.ARRIVAL_RADIUS_M
    assert np.all(v[inside] <= geo.ARRIVAL_SPEED_M_S + 1e-12)
    # outside: a braking profile at GOAL_BRAKE_ACCEL_M_S2, reached GOAL_LAG_S of flight early
    far = 10.0
    expected = np.sqrt(
        geo.ARRIVAL_SPEED_M_S**2
        + 2 * geo.GOAL_BRAKE_ACCEL_M_S2 * (far - geo.ARRIVAL_RADIUS_M - 1.0)
    )
    assert geo._arrival_profile(np.array([far]), np.array([1.0 / geo.GOAL_LAG_S]))[0] == (
        pytest.approx(expected)
    )


def test_free_distance_ahead_counts_only_what_lies_along_the_path(surface) -> None:
    planner = _planner(ONE_CIRCLE, [[90.0, 90.0]], surface)
    east = np.array([[0.0, 1.0]])
    # straight at the circle: its inflated surface (radius 6.5) is 5.5 m ahead
    assert planner._free_ahead(np.array([[50.0, 38.0]]), east)[0] == pytest.approx(5.5)
    # passing 7 m from its centre: nothing ahead, however close the circle is
    assert planner._free_ahead(np.array([[57.0, 40.0]]), east)[0] == 1e9
    # inside the safety ring, flying out of it: nothing ahead (not 0, which would hold it there)
    assert planner._free_ahead(np.array([[50.0, 44.0]]), -east)[0] == 1e9
    # an obstacle beyond the stopping distance does not brake yet
    assert planner._free_ahead(np.array([[50.0, 20.0]]), east)[0] == 1e9


def test_two_vehicles_closing_in_brake_into_the_same_gap(surface) -> None:
    open_world = World(GridMap(100, 100, 1.0), ObstacleSet.of([]), safety_radius_m=1.5)
    planner = _planner(open_world, [[50.0, 90.0], [50.0, 10.0]], surface)
    pos = np.array([[50.0, 40.0], [50.0, 52.0]])  # 12 m apart on one line
    head_on = np.array([[0.0, 5.0], [0.0, -5.0]])
    ctx = planner._context(0.0, pos, head_on, NO_MOVING)
    cap = planner._mutual_brake(ctx, np.zeros(2))
    a, d_min = planner.params.brake_accel_m_s2, planner.params.min_separation_m
    alone = np.sqrt(2 * a * (12.0 - d_min))  # the cap if the other stood still
    expected = np.sqrt(2 * a * (12.0 - d_min) - 5.0**2)
    np.testing.assert_allclose(cap, expected)
    assert np.all(cap < alone - 1.0)
    # abreast, or one flying away from the other: no cap
    for vel in ([[5.0, 0.0], [5.0, 0.0]], [[0.0, 5.0], [0.0, 5.0]]):
        ctx = planner._context(0.0, pos, np.array(vel), NO_MOVING)
        assert np.all(np.isinf(planner._mutual_brake(ctx, np.zeros(2))))


def test_a_single_vehicle_in_the_open_flies_at_the_bound(surface) -> None:
    doc = {
        "name": "open",
        "map": {"size_cells": [60, 60]},
        "vehicles": [
            {"name": "lead", "role": "leader", "start_cells": [10, 10], "goal_cells": [50, 40]}
        ],
        "sim": {"t_max_s": 60.0},
    }
    sc = scenario_from_mapping(doc)
    res = simulate(sc, "fcdapf_geo", surface=surface)
    m = compute_metrics(res)
    # the old law (fuzzy slowdown within 8 m of the goal, then the position loop alone inside
    # the capture radius) settled at 1.03 x the bound here, fcdapf at 1.11 x
    assert m.formed and m.ratio < 1.0
    d = np.linalg.norm(res.pos_ned_m[:, 0, :2] - sc.goals_ne_m[0], axis=-1)
    inside = int(np.argmax(d <= geo.ARRIVAL_RADIUS_M))
    assert d[inside:].max() <= sc.metrics.tolerance_m  # no overshoot out of the tolerance


def test_head_on_vehicles_keep_their_separation(paper_spec, surface, monkeypatch) -> None:
    """s000086: two vehicles meet head-on at cruise speed. Braking each as if the other stood
    still (the mutual brake off) brings them 1.2 m apart, inside the 2 m separation."""
    res, m = _fly_sweep_scenario(paper_spec, 86, surface)
    min_separation = res.scenario.params.min_separation_m
    assert m.formed and m.vehicle_collisions == 0
    assert m.min_vehicle_separation_m > min_separation
    monkeypatch.setattr(
        geo.FCDAPFGeo, "_mutual_brake", lambda self, ctx, r: np.full(self.n, np.inf)
    )
    _, without = _fly_sweep_scenario(paper_spec, 86, surface)
    assert without.min_vehicle_separation_m < min_separation


def test_a_vehicle_in_a_moving_obstacles_path_leaves_it_in_time(
    paper_spec, surface, monkeypatch
) -> None:
    """s000151: a moving obstacle runs over a vehicle waiting in its slot. Leaving for the
    nearest free cell, held by the arrival profile near its goal, it is hit (0.45 m from the
    obstacle's surface, inside the vehicle's radius)."""
    res, m = _fly_sweep_scenario(paper_spec, 151, surface)
    radius = res.scenario.world.vehicle_radius_m
    assert m.formed and m.obstacle_collisions == 0
    assert m.min_obstacle_clearance_m > radius
    monkeypatch.setattr(geo.FCDAPFGeo, "_nearest_free", GridPotentialPlanner._nearest_free)
    _, without = _fly_sweep_scenario(paper_spec, 151, surface)
    assert without.obstacle_collisions > 0


def test_a_vehicle_behind_parked_vehicles_replans_around_them(
    paper_spec, surface, monkeypatch
) -> None:
    """s000274: one vehicle's way to its slot runs past three vehicles already parked in
    theirs; without the replan their repulsion holds it short of its slot to the end."""
    planners: list[geo.FCDAPFGeo] = []
    init = geo.FCDAPFGeo.__init__

    def keep(self, *args, **kwargs) -> None:
        init(self, *args, **kwargs)
        planners.append(self)

    monkeypatch.setattr(geo.FCDAPFGeo, "__init__", keep)
    _, m = _fly_sweep_scenario(paper_spec, 274, surface)
    assert m.formed and m.vehicle_collisions == 0
    assert len(planners[0]._avoid[3]) == 3  # vehicle 3 routed around the three parked ones
    monkeypatch.setattr(geo, "STALL_S", np.inf)
    _, without = _fly_sweep_scenario(paper_spec, 274, surface)
    assert not without.formed


def test_a_slot_near_a_stopped_moving_obstacle_is_reached(paper_spec, surface, monkeypatch) -> None:
    """s000736: the moving obstacle stops 9 m from a slot; if it still repelled, the vehicle
    would stay short of that slot to the end."""
    _, m = _fly_sweep_scenario(paper_spec, 736, surface)
    assert m.formed and m.vehicle_collisions + m.obstacle_collisions == 0
    monkeypatch.setattr(
        geo.FCDAPFGeo, "_moving_repulsion", lambda self, ctx: self.moving_repulsion(ctx)
    )
    _, without = _fly_sweep_scenario(paper_spec, 736, surface)
    assert not without.formed

"""Scenario generator: reproducible per (seed, index), valid scenarios only, bound attached."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav.planner.geodesic import geodesic_distance
from fcdapf_mav.planner.metrics import lower_bound
from fcdapf_mav.sweep.errors import GeneratorError, SweepSpecError
from fcdapf_mav.sweep.generator import generate_scenario
from fcdapf_mav.sweep.spec import spec_from_mapping

SPEC = spec_from_mapping(
    {
        "name": "gen",
        "seed": 5,
        "generator": {
            "map_side_m": [40, 60],
            "static": {"density": [0.05, 0.15], "max_count": 8, "box_fraction": 0.5},
            "moving": {"count": [0, 2]},
            "formation": {"v_fraction": 0.5, "followers_per_side": [1, 3], "vehicles": [2, 4]},
            "min_travel_m": 10.0,
        },
    }
)
N = 8


@pytest.fixture(scope="module")
def scenarios():
    return [generate_scenario(SPEC.generator, SPEC.sim, SPEC.seed, i) for i in range(N)]


def test_same_seed_and_index_give_the_same_scenario(scenarios) -> None:
    again = generate_scenario(SPEC.generator, SPEC.sim, SPEC.seed, 7)
    assert again.mapping == scenarios[7].mapping
    assert again.bound_s == scenarios[7].bound_s
    other = generate_scenario(SPEC.generator, SPEC.sim, SPEC.seed + 1, 7)
    assert other.mapping != scenarios[7].mapping
    assert len({str(s.mapping["obstacles"]) for s in scenarios}) == N  # all different


def test_every_scenario_is_valid_and_carries_its_bound(scenarios) -> None:
    g = SPEC.generator
    kinds = set()
    for gen in scenarios:
        sc = gen.scenario()
        kinds.add(gen.features["formation"])
        assert sc.n == gen.features["n_vehicles"] == len(gen.shortest_path_m)
        side = gen.features["map_side_m"]
        assert g.map_side_m.lo <= side <= g.map_side_m.hi
        occ = sc.world.static_occupancy()
        grid = sc.world.grid
        starts, goals = sc.starts_ne_m, sc.goals_ne_m
        # starts and goals in free cells, starts apart, far enough from every goal
        assert not occ[tuple(grid.cell_of(starts).T)].any()
        assert not occ[tuple(grid.cell_of(goals).T)].any()
        d_sg = np.linalg.norm(starts[:, None] - goals[None], axis=-1)
        assert d_sg.min() >= g.min_travel_m
        if sc.n > 1:
            d_ss = np.linalg.norm(starts[:, None] - starts[None], axis=-1)
            assert d_ss[~np.eye(sc.n, dtype=bool)].min() >= g.start_separation_m
        # reachable on the planning grid
        for i in range(sc.n):
            d = geodesic_distance(~occ, tuple(grid.cell_of(goals[i : i + 1])[0]), grid.cell_m)
            assert math.isfinite(d[tuple(grid.cell_of(starts[i : i + 1])[0])])
        # the bound is the planner's own lower bound, and at least the straight-line time
        bound, shortest = lower_bound(sc)
        assert gen.bound_s == pytest.approx(bound)
        np.testing.assert_allclose(gen.shortest_path_m, shortest)
        assert np.all(
            np.asarray(gen.shortest_path_m) >= np.linalg.norm(goals - starts, axis=1) - 1e-9
        )
        assert gen.mapping["sim"]["t_max_s"] == pytest.approx(SPEC.sim.t_max_for(bound), abs=1e-3)
        # no moving obstacle starts on a vehicle
        for mv in sc.world.moving.obstacles:
            p0 = mv.position_at(0.0)
            assert (
                np.linalg.norm(starts - p0, axis=1).min() > mv.radius_m + sc.world.safety_radius_m
            )
        if gen.features["formation"] == "v":
            left, right = gen.features["followers_left"], gen.features["followers_right"]
            assert left + right + 1 == sc.n and 1 <= left <= 3 and right <= left
    assert kinds == {"v", "explicit"}


def test_impossible_ranges_raise_a_clear_error() -> None:
    spec = spec_from_mapping(
        {
            "name": "full",
            "generator": {
                "map_side_m": [20, 20],
                "static": {"density": [0.6, 0.6], "max_count": 40},
                "min_travel_m": 30.0,
                "max_attempts": 5,
            },
        }
    )
    with pytest.raises(GeneratorError, match=r"s000003 \(seed 1\): no valid draw in 5 attempts"):
        generate_scenario(spec.generator, spec.sim, spec.seed, 3)


@pytest.mark.parametrize(
    ("doc", "path"),
    [
        ({"name": "x", "algoritms": ["fcd"]}, "algoritms"),
        ({"name": "x", "algorithms": ["fcd", "astar"]}, r"algorithms\[1\]"),
        ({"name": "x", "generator": {"static": {"density": [0.3, 0.1]}}}, "static.density"),
        ({"name": "x", "generator": {"formation": {"followers_per_side": [1, 11]}}}, "followers"),
        ({"name": "x", "sim": {"dt_s": 0.03}}, r"sim\.dt_s"),
        ({"name": "x", "scenarios": 2.5}, "scenarios"),
        ({"seed": 1}, "name"),
    ],
)
def test_bad_specs_name_the_key(doc, path) -> None:
    with pytest.raises(SweepSpecError, match=path):
        spec_from_mapping(doc)


def test_run_keys_and_identity() -> None:
    spec = spec_from_mapping(
        {
            "name": "k",
            "scenarios": 3,
            "algorithms": ["fcd", "fcdapf"],
            "fleet_model": {"scenarios": 2},
        }
    )
    ids = [k.run_id for k in spec.run_keys()]
    assert len(ids) == len(set(ids)) == 3 * 2 + 2 * 2
    assert "s000001/fcdapf/fleet_model" in ids and "s000002/fcd/fleet_model" not in ids
    bigger = spec_from_mapping({**spec.to_mapping(), "scenarios": 10})
    assert bigger.identity() == spec.identity()  # extending a sweep keeps its identity
    assert spec_from_mapping({**spec.to_mapping(), "seed": 2}).identity() != spec.identity()

"""Fuzzy rule base: the compiled lookup agrees with skfuzzy's compute(); shape of the surface."""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner.fuzzy import (
    LOOKUP_TOLERANCE,
    ExactFuzzy,
    FuzzySurface,
    build_control_system,
    evaluate_exact,
)


def test_lookup_agrees_with_compute_on_random_points(surface: FuzzySurface) -> None:
    rng = np.random.default_rng(2024)
    n = 300
    d = rng.uniform(-1.0, 30.0, n)  # beyond the universes too: both clip
    c = rng.uniform(-0.5, 12.0, n)
    h = rng.uniform(-np.pi, np.pi, n)
    exact_speed, exact_turn = evaluate_exact(build_control_system(), d, c, h)
    speed, turn = surface.lookup(d, c, h)
    err_speed = np.abs(speed - exact_speed)
    err_turn = np.abs(turn - exact_turn)
    assert err_speed.max() <= LOOKUP_TOLERANCE["speed_frac"]
    assert err_turn.max() <= LOOKUP_TOLERANCE["turn_rad"]
    assert np.median(err_speed) < 0.005


def test_single_point_compute_matches_array_compute(surface: FuzzySurface) -> None:
    exact = ExactFuzzy()
    for d, c, h in [(20.0, 8.0, 0.0), (0.5, 8.0, 0.0), (10.0, 0.2, 1.0), (3.0, 4.0, -2.5)]:
        s1, t1 = exact(d, c, h)
        s2, t2 = evaluate_exact(build_control_system(), np.array([d]), np.array([c]), np.array([h]))
        assert s1 == s2[0]
        assert t1 == t2[0]
        ls, lt = surface.lookup(d, c, h)
        assert abs(float(ls) - s1) <= LOOKUP_TOLERANCE["speed_frac"]
        assert abs(float(lt) - t1) <= LOOKUP_TOLERANCE["turn_rad"]


def test_rule_base_behaviour(surface: FuzzySurface) -> None:
    fast, _ = surface.lookup(20.0, 9.0, 0.0)
    near, _ = surface.lookup(0.5, 9.0, 0.0)
    danger, _ = surface.lookup(20.0, 0.2, 0.0)
    turning, _ = surface.lookup(20.0, 9.0, 2.0)
    assert abs(float(fast) - 1.0) < 1e-9  # rule 1 alone: fast, centroid 1.0
    assert abs(float(near) - 0.3) < 1e-6  # rule 3 alone: slow, centroid 0.3
    assert float(danger) < 0.5 < float(fast)
    assert float(turning) < 0.5
    # Speed is even and turn odd in the heading error; the turn never exceeds the error's sense.
    h = np.linspace(-np.pi, np.pi, 41)
    s_pos, t_pos = surface.lookup(np.full(41, 6.0), np.full(41, 4.0), h)
    s_neg, t_neg = surface.lookup(np.full(41, 6.0), np.full(41, 4.0), -h)
    np.testing.assert_allclose(s_pos, s_neg, atol=1e-12)
    np.testing.assert_allclose(t_pos, -t_neg, atol=1e-12)
    assert np.all(t_pos * h >= -1e-12)
    assert np.all(np.abs(t_pos) <= 0.81)
    assert np.all(np.isfinite(surface.speed_frac)) and np.all(np.isfinite(surface.turn_rad))

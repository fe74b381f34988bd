"""V formation (eqs 13-16, typo fixed, n followers per side, headings) and slot assignment."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.formation import assign_slots, v_slots, v_slots_for_heading
from fcdapf_mav.planner.geometry import bearing, wrap_angle
from fcdapf_mav.planner.grid import PaperFrame


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 200.0, -45.0])
def test_v_slots_distances_bearings_and_symmetry(n: int, heading_deg: float) -> None:
    leader = np.array([40.0, -10.0])
    spacing, half = 7.5, math.radians(35.0)
    heading = math.radians(heading_deg)
    slots = v_slots_for_heading(leader, n, n, spacing, heading, half)
    assert slots.shape == (1 + 2 * n, 2)
    np.testing.assert_allclose(slots[0], leader)
    left, right = slots[1 : 1 + n], slots[1 + n :]
    i = np.arange(1, n + 1)
    np.testing.assert_allclose(np.linalg.norm(left - leader, axis=1), i * spacing)
    np.testing.assert_allclose(np.linalg.norm(right - leader, axis=1), i * spacing)
    # Left branch at bearing heading + 180 + half, right at heading + 180 - half.
    b_left = bearing(left - leader)
    b_right = bearing(right - leader)
    np.testing.assert_allclose(wrap_angle(b_left - (heading + math.pi + half)), 0.0, atol=1e-12)
    np.testing.assert_allclose(wrap_angle(b_right - (heading + math.pi - half)), 0.0, atol=1e-12)
    # Mirror symmetry about the heading axis; followers behind the leader, left on the left.
    axis = np.array([math.cos(heading), math.sin(heading)])
    rel_l, rel_r = left - leader, right - leader
    np.testing.assert_allclose(rel_l @ axis, rel_r @ axis)
    cross_l = axis[0] * rel_l[:, 1] - axis[1] * rel_l[:, 0]
    cross_r = axis[0] * rel_r[:, 1] - axis[1] * rel_r[:, 0]
    np.testing.assert_allclose(cross_l, -cross_r)
    assert np.all(rel_l @ axis < 0.0)
    assert np.all(cross_l < 0.0)  # NED: negative cross = to the left of the heading


def test_eqs_13_to_16_with_the_right_branch_x_fixed() -> None:
    """Paper frame: y north, x east; eq 16 must be x_i^R = x + i D sin(theta2)."""
    frame = PaperFrame()
    leader_xy = np.array([60.0, 60.0])
    d, th1, th2 = 5.0, math.radians(200.0), math.radians(130.0)
    slots = v_slots(frame.to_ne(leader_xy), 2, 2, d, th1, th2)
    xy = frame.from_ne(slots)
    for i in (1, 2):
        x_l, y_l = xy[i]
        x_r, y_r = xy[2 + i]
        assert y_l == pytest.approx(60.0 + i * d * math.cos(th1))  # eq 13
        assert x_l == pytest.approx(60.0 + i * d * math.sin(th1))  # eq 14
        assert y_r == pytest.approx(60.0 + i * d * math.cos(th2))  # eq 15
        assert x_r == pytest.approx(60.0 + i * d * math.sin(th2))  # eq 16, corrected


def test_paper_experiment_3_goals_are_a_symmetric_v() -> None:
    frame = PaperFrame()
    slots = v_slots_for_heading(
        frame.to_ne(np.array([60.0, 60.0])), 1, 1, 10 * math.sqrt(2), 0.0, math.radians(45.0)
    )
    np.testing.assert_allclose(frame.from_ne(slots), [[60, 60], [50, 50], [70, 50]], atol=1e-12)


def test_unequal_branches_and_errors() -> None:
    slots = v_slots(np.zeros(2), 3, 1, 2.0, math.pi, math.pi / 2)
    assert slots.shape == (5, 2)
    np.testing.assert_allclose(slots[3], [-6.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(slots[4], [0.0, 2.0], atol=1e-12)
    with pytest.raises(PlannerInputError, match="spacing_m"):
        v_slots(np.zeros(2), 1, 1, -1.0, 0.0, 0.0)
    with pytest.raises(PlannerInputError, match="half_angle_rad"):
        v_slots_for_heading(np.zeros(2), 1, 1, 1.0, 0.0, 2.0)


def test_hungarian_assignment_is_optimal_and_keeps_the_leader() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        n = 5
        pos = rng.uniform(0, 100, (n, 2))
        slots = rng.uniform(0, 100, (n, 2))
        leader = int(rng.integers(n))
        slot_of = assign_slots(pos, slots, leader)
        assert slot_of[leader] == 0
        assert sorted(slot_of.tolist()) == list(range(n))
        cost = np.linalg.norm(pos - slots[slot_of], axis=1).sum()
        followers = [i for i in range(n) if i != leader]
        best = min(
            sum(np.linalg.norm(pos[f] - slots[s]) for f, s in zip(followers, perm, strict=True))
            for perm in itertools.permutations(range(1, n))
        ) + np.linalg.norm(pos[leader] - slots[0])
        assert cost == pytest.approx(best)

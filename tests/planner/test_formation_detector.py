"""The one formation detector on hand-made tracks: numbers, edge cases, incremental == batch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav.formation_detector import (
    FormationCriterion,
    FormationDetector,
    FormationInputError,
    detect,
    formed_mask,
)

SLOTS = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
AWAY = SLOTS + np.array([5.0, 0.0])
CRIT = FormationCriterion(tolerance_m=1.0, settle_speed_m_s=0.3, dwell_s=2.0)


def track(states: str) -> tuple[np.ndarray, np.ndarray]:
    """One sample per second; ``F`` = every vehicle on its slot, ``.`` = every vehicle 5 m away."""
    t = np.arange(len(states), dtype=np.float64)
    pos = np.stack([SLOTS if c == "F" else AWAY for c in states])
    return t, pos


def test_never_formed() -> None:
    t, pos = track("..........")
    st = detect(t, pos, SLOTS, CRIT)
    assert not st.formed and not st.formed_now
    assert st.first_formed_s is None and st.first_formed_confirmed_s is None
    assert st.settled_s is None and st.held_fraction is None and st.formed_since_s is None
    assert st.t_s == 9.0


def test_formed_then_broken() -> None:
    #          0123456789
    t, pos = track("..FFFF....")
    st = detect(t, pos, SLOTS, CRIT)
    assert st.first_formed_s == 2.0
    assert st.first_formed_confirmed_s == 4.0  # the dwell (2 s) is complete at t = 4
    assert st.settled_s is None and not st.formed_now
    # formed over [2, 6) of the 7 s since first formed (zero-order hold)
    assert st.held_fraction == pytest.approx(4.0 / 7.0)


def test_a_break_shorter_than_the_dwell_before_it_held_restarts_the_clock() -> None:
    #          0123456789
    t, pos = track(".FF.FFFFFF")
    st = detect(t, pos, SLOTS, CRIT)
    assert st.first_formed_s == 4.0  # 1-2 lasted 1 s < dwell
    assert st.settled_s == 4.0
    assert st.held_fraction == 1.0


def test_a_short_break_after_it_held_moves_only_the_settled_time() -> None:
    #              01234567890
    t, pos = track("FFFFFF.FFFF")
    st = detect(t, pos, SLOTS, CRIT)
    assert st.first_formed_s == 0.0
    assert st.settled_s == 7.0
    assert st.held_fraction == pytest.approx(9.0 / 10.0)


def test_final_interval_shorter_than_the_dwell_is_not_settled() -> None:
    t, pos = track("FFF....FF")
    st = detect(t, pos, SLOTS, CRIT)
    assert st.first_formed_s == 0.0
    assert st.formed_now and st.formed_since_s == 7.0
    assert st.settled_s is None  # 7-8 lasted 1 s < dwell


def test_zero_dwell_counts_a_single_sample() -> None:
    t, pos = track("...F")
    st = detect(t, pos, SLOTS, FormationCriterion(1.0, 0.3, 0.0))
    assert st.first_formed_s == 3.0 and st.settled_s == 3.0 and st.held_fraction == 1.0


def test_dwell_is_reached_by_sample_times_accumulated_as_k_dt() -> None:
    dt = 0.1
    t = np.cumsum(np.full(40, dt)) - dt  # 0, 0.1, ... with rounding error
    pos = np.stack([AWAY] * 10 + [SLOTS] * 30)
    st = detect(t, pos, SLOTS, FormationCriterion(1.0, 0.3, 1.0))
    assert st.first_formed_s == pytest.approx(1.0)
    assert st.first_formed_confirmed_s == pytest.approx(2.0)


def test_tolerance_speed_and_nan() -> None:
    pos = SLOTS + np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])  # exactly 1.0 m off: inside
    vel = np.zeros((3, 2))
    assert formed_mask(pos, SLOTS, CRIT, vel)
    assert not formed_mask(SLOTS + np.array([[1.01, 0.0], [0, 0], [0, 0]]), SLOTS, CRIT, vel)
    vel[1] = [0.3, 0.0]  # exactly the settle speed: settled
    assert formed_mask(pos, SLOTS, CRIT, vel)
    vel[1] = [0.3, 0.01]
    assert not formed_mask(pos, SLOTS, CRIT, vel)
    assert formed_mask(pos, SLOTS, CRIT, None)  # speed not checked without velocities
    # 3-D positions and velocities: only the horizontal part counts
    pos3 = np.hstack([SLOTS, np.full((3, 1), -10.0)])
    vel3 = np.hstack([np.zeros((3, 2)), np.full((3, 1), 2.0)])
    assert formed_mask(pos3, SLOTS, CRIT, vel3)
    bad = SLOTS.copy()
    bad[2, 0] = np.nan
    assert not formed_mask(bad, SLOTS, CRIT)
    # vectorised over leading axes
    many = np.stack([SLOTS, AWAY, SLOTS])
    np.testing.assert_array_equal(formed_mask(many, SLOTS, CRIT), [True, False, True])


def test_absent_vehicles_are_ignored() -> None:
    # vehicle 2 never reaches its slot; it is lost (inactive) from t = 5 on
    t = np.arange(10, dtype=np.float64)
    pos = np.stack([SLOTS] * 10)
    pos[:, 2] = [50.0, 50.0]
    active = np.ones((10, 3), bool)
    active[5:, 2] = False
    st = detect(t, pos, SLOTS, CRIT, active=active)
    assert st.first_formed_s == 5.0 and st.settled_s == 5.0
    assert detect(t, pos, SLOTS, CRIT).first_formed_s is None  # all active: never formed
    # a vehicle absent throughout (an (N,) mask)
    assert detect(t, pos, SLOTS, CRIT, active=np.array([True, True, False])).first_formed_s == 0.0
    # nobody left: nothing to form
    assert not formed_mask(SLOTS, SLOTS, CRIT, active=np.zeros(3, bool))


def test_slots_may_change_per_sample() -> None:
    t = np.arange(6, dtype=np.float64)
    pos = np.stack([SLOTS] * 6)
    slots = np.stack([AWAY] * 3 + [SLOTS] * 3)  # re-planned slots from t = 3
    assert detect(t, pos, slots, CRIT).first_formed_s == 3.0


def test_incremental_equals_batch_on_random_tracks() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        n_t, n = 200, 4
        t = np.cumsum(rng.uniform(0.01, 0.2, n_t))
        slots = rng.uniform(0, 50, (n, 2))
        on = rng.random(n_t) < 0.7
        on = np.repeat(on[::10], 10)[:n_t]  # runs of 10 samples
        pos = slots + rng.normal(0, 0.2, (n_t, n, 2)) + (~on)[:, None, None] * 3.0
        vel = rng.normal(0, 0.1, (n_t, n, 2))
        active = rng.random((n_t, n)) < 0.95
        crit = FormationCriterion(0.8, 0.25, float(rng.uniform(0, 1.5)))
        det = FormationDetector(crit)
        for k in range(n_t):
            inc = det.update(t[k], pos[k], slots, vel[k], active[k])
        assert inc == detect(t, pos, slots, crit, vel, active)


def test_bad_input_is_named() -> None:
    det = FormationDetector(CRIT)
    det.update(1.0, SLOTS, SLOTS)
    with pytest.raises(FormationInputError, match=r"t_s = 1.0: expected a time after"):
        det.update(1.0, SLOTS, SLOTS)
    with pytest.raises(FormationInputError, match=r"pos_m = .*\(4,\).*expected shape"):
        det.update(2.0, np.zeros(4), SLOTS)
    with pytest.raises(FormationInputError, match="slots_ne_m"):
        det.update(2.0, SLOTS, SLOTS[:2])
    with pytest.raises(FormationInputError, match="active"):
        det.update(2.0, SLOTS, SLOTS, active=np.ones(3))
    with pytest.raises(FormationInputError, match=r"tolerance_m = 0\.0"):
        FormationCriterion(tolerance_m=0.0)
    with pytest.raises(FormationInputError, match="dwell_s = nan"):
        FormationCriterion(dwell_s=math.nan)
    with pytest.raises(FormationInputError, match="settle_speed_m_s"):
        FormationCriterion(settle_speed_m_s=-1.0)
    assert det.status.t_s == 1.0  # refused samples change nothing


@pytest.mark.parametrize("dim", [2, 3])
def test_single_sample_fast_path_equals_the_batched_test(dim: int) -> None:
    """One (N, 2|3) sample is answered by a compiled loop; a stack of samples by NumPy: the two
    agree on every sample, NaN included, with and without a speed check."""
    rng = np.random.default_rng(3)
    slots = rng.uniform(-5, 5, (4, 2))
    pos = np.zeros((400, 4, dim))
    pos[..., :2] = slots
    pos += rng.normal(0, 0.5, pos.shape)
    vel = rng.normal(0, 0.3, (400, 4, dim))
    pos[::37, 1, 0] = np.nan
    vel[::41, 2, 1] = np.nan
    for crit in (FormationCriterion(1.0, 0.4, 0.0), FormationCriterion(1.2, math.inf, 0.0)):
        batch = formed_mask(pos, slots, crit, vel)
        single = [bool(formed_mask(pos[k], slots, crit, vel[k])) for k in range(400)]
        assert single == batch.tolist() and 0 < sum(single) < 400
        no_speed = [bool(formed_mask(pos[k], slots, crit)) for k in range(400)]
        assert no_speed == formed_mask(pos, slots, crit).tolist()


def test_advance_is_update_formed_without_the_status() -> None:
    rng = np.random.default_rng(5)
    flags = rng.random(300) < 0.7
    a, b = FormationDetector(CRIT), FormationDetector(CRIT)
    for k, f in enumerate(flags):
        t = 0.1 * (k + 1)
        assert a.advance(t, bool(f)) == b.update_formed(t, bool(f)).formed_since_s
    assert a.status == b.status

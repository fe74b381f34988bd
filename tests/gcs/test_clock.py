"""The ground station's clocks: vehicle time where it exists, never frozen, never ahead of a
vehicle that still talks. Wall times are given explicitly, so these run in no time."""

from __future__ import annotations

import math

import pytest

from fcdapf_mav.gcs import clock as ck
from fcdapf_mav.gcs.clock import FleetClock, ScaledClock, wait_until


def test_a_slow_source_is_followed_and_never_overtaken():
    s = ck._Stall(grace_wall_s=0.5)
    w0 = s.source_changed_wall
    # a starved simulator: 0.3 s of vehicle time per wall second, sampled at 5 Hz wall
    readings = [s.advance(0.06 * k, w0 + 0.2 * k) for k in range(1, 100)]
    assert readings[-1] == pytest.approx(0.06 * 99)
    assert readings == sorted(readings)


def test_a_silent_source_runs_on_at_real_time_after_the_grace():
    s = ck._Stall(grace_wall_s=0.5)
    w0 = s.source_changed_wall
    assert s.advance(2.0, w0 + 0.1) == 2.0
    assert s.advance(2.0, w0 + 0.5) == 2.0  # within the grace: stands still
    # 3 s of silence: the grace costs nothing, the clock has run at real time from the change
    assert s.advance(2.0, w0 + 3.1) == pytest.approx(2.0 + 3.0 * ck.BACKSTOP_RATE)
    # the source comes back behind the clock: the clock waits for it, never goes back
    assert s.advance(2.5, w0 + 3.2) == pytest.approx(5.0)
    assert s.advance(6.0, w0 + 3.3) == 6.0


def test_vehicle_clock_measures_the_speedup_and_extrapolates_a_little():
    fleet = FleetClock(speedup=1.0)
    vc = fleet.vehicle_clock()
    w = 1000.0
    for k in range(60):  # 10x: 0.5 s of vehicle time every 50 ms of wall
        vc.observe(10_000 + 500 * k, wall=w + 0.05 * k)
    assert vc.speedup == pytest.approx(10.0, rel=1e-6)
    last_wall = w + 0.05 * 59
    t_last = vc.sample_time_s(last_wall)
    assert vc.sample_time_s(last_wall + 0.01) == pytest.approx(t_last + 0.1)
    # silent: at most MAX_EXTRAPOLATE_S past the last sample, however long the silence
    assert vc.sample_time_s(last_wall + 60.0) == pytest.approx(t_last + ck.MAX_EXTRAPOLATE_S)


def test_a_reboot_keeps_the_run_axis_going():
    fleet = FleetClock()
    vc = fleet.vehicle_clock()
    vc.observe(50_000, wall=1.0)
    vc.observe(51_000, wall=2.0)
    before = vc.sample_time_s(2.0)
    vc.observe(200, wall=2.1)  # time_boot_ms restarted
    assert vc.reboots == 1 and vc.sample_time_s(2.1) >= before


def test_the_fleet_follows_the_furthest_vehicle_so_one_silence_stalls_nothing():
    fleet = FleetClock()
    a, b = fleet.vehicle_clock(), fleet.vehicle_clock()
    t0 = fleet.now_s()
    a.observe(0)
    b.observe(0)
    assert fleet.now_s() >= t0
    # b falls silent for good; a goes on: the fleet's time is a's
    import time

    w = time.monotonic()
    for k in range(1, 40):
        a.observe(100 * k, wall=w + 0.1 * k)
    assert a.sample_time_s(w + 3.9) == pytest.approx(fleet.now_s(), abs=ck.MAX_EXTRAPOLATE_S + 1)
    assert fleet.now_s() - b.sample_time_s(time.monotonic()) > 3.0


def test_waits_end_on_vehicle_time_or_the_wall_backstop():
    clk = ScaledClock(100.0)
    assert not wait_until(clk, lambda: False, 1.0)  # 10 ms of wall at 100x

    class Frozen:
        speedup = 1.0

        def now_s(self) -> float:
            return 0.0

        def observe(self, time_boot_ms: int) -> None:
            pass

    assert not wait_until(Frozen(), lambda: False, 1e9, wall_backstop_s=0.05)
    assert ck.backstop_wall_s(ScaledClock(10.0), 30.0) >= 30.0  # even a real-time clock ends it


def test_one_clock_fed_by_many_links_takes_a_late_sample_as_late_not_as_a_reboot():
    """``--emulator-process``: every link feeds the emulator's one clock; a starved link's
    backlog arrives seconds behind the others' samples."""
    import time

    w = time.monotonic()
    for jump, reboots in ((ck.REBOOT_JUMP_S, 1), (math.inf, 0)):
        fleet = FleetClock()
        clock = fleet.vehicle_clock(reboot_jump_s=jump)
        clock.observe(20_000, wall=w)
        ahead = clock.sample_time_s(w)
        clock.observe(12_000, wall=w)  # 8 s behind: a reboot for one vehicle's own clock
        assert clock.reboots == reboots
        if reboots == 0:
            assert clock.sample_time_s(w) == ahead  # the run's time keeps the freshest sample
            clock.observe(20_100, wall=w)
            assert clock.sample_time_s(w) == pytest.approx(ahead + 0.1)

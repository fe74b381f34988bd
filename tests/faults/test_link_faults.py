"""The fault table (docs/ground-station.md, ``tests/faults/``), flown: each row through the relay
against the built-in emulator.

Every run must end by itself (``RUN_WALL_LIMIT_S`` is only the backstop against a hang) with
every file of the run folder written, and each vehicle left landed or holding, whatever the
fault.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from fcdapf_mav.gcs.watch import LINK_LOSS, VEHICLE_FAULT
from fcdapf_mav.logs.tlog import read_tlog

from .conftest import wait_for

PLAN_AT_S = 3.0
"""Faults start this far into the planning phase (vehicle time), vehicles all in OFFBOARD."""
GAP_LIMIT_S = 0.25
"""The other vehicles' setpoint stream may pause at most this long during a cut (vehicle s):
five periods of 20 Hz. The fault it guards against paused everyone's stream for about the cut
(0.31 s for a 0.5 s cut); a healthy stream pauses a period or two when this shared
process (relay, emulator, ground station) is descheduled (0.109 s seen once in the suite)."""
GAP_SPEEDUP = 2.0
HOSTILE_SPEEDUP = 2.0


def run_files_ok(res) -> None:
    """.tlog readable, one CSV per vehicle, summary.json and the PNG present."""
    d = res.run_dir
    tlog = d / "mav.tlog"
    assert tlog.is_file() and tlog.stat().st_size > 0
    assert res.export is not None, "export missing"
    assert (d / "summary.json").is_file() and (d / "trajectory.png").is_file()
    assert len(list(d.glob("vehicle_*.csv"))) == 3
    assert sum(1 for _ in read_tlog(tlog)) > 100


def max_gap_s(times: list[float], t0: float, t1: float) -> float:
    """Longest pause (s) between setpoints sent in [t0, t1] (bounds included)."""
    t = np.asarray(times)
    inside = t[(t >= t0 - 0.2) & (t <= t1 + 0.2)]
    assert inside.size >= 2, "no setpoints at all around the cut"
    return float(np.max(np.diff(inside)))


def test_hostile_lossy_links_still_form(rig):
    """10 % loss each way on every link; 10,000 mixed hostile datagrams (valid frames of other
    systems, spoofed heartbeats of system 1 showing AUTO.LAND, junk, half frames) from 1,000
    source ports at green's port; unsigned heartbeats of system 200 at yellow; then a 0.6 s cut
    of blue. The formation forms, no link is called lost, nobody leaves OFFBOARD (that would be
    a vehicle fault and fail the run), and nothing hostile reaches the .tlog.

    At 2x, not the rig's 5x: the relay, its injector, the emulator and the ground station share
    this process (one GIL) on two cores, and the flood at 4 kHz of wall time is the heaviest
    load of the suite. PX4's offboard loss (1 s of vehicle time) is 0.5 s of wall time here."""
    from fcdapf_mav.relay import Faults

    r = rig(speedup=HOSTILE_SPEEDUP)
    r.relay.set_faults("all", "both", Faults(drop=0.1))
    r.start()
    r.planning_at(PLAN_AT_S)
    r.relay.inject("green", "mixed", 10_000, target="gcs", rate_hz=4000, source_ports=1000)
    r.relay.inject("green", "spoof_heartbeat", 50, target="gcs", rate_hz=200)
    r.relay.inject("yellow", "foreign", 200, target="vehicle", rate_hz=100, sysid=200)
    wait_for(lambda: r.relay.injections_running() == 0, 30.0, "the end of the injections")
    # 0.6 s, not the 0.9 s of the clean-link test below: with 10 % of the setpoints lost too,
    # the last one before a 0.9 s cut and the first after it can both be lost, and PX4's
    # COM_OF_LOSS_T (1 s) rightly fires
    r.relay.cut("blue", seconds=0.6, clock="vehicle")
    res = r.finish()
    assert res.ok, res.reason
    assert not res.faults and all(lk.link_losses == 0 for lk in r.runner.links)
    green_rx = r.link("green").rx_counters()
    assert green_rx.foreign_datagrams >= 9000, green_rx  # strangers counted and dropped
    sysids = {rec.msg.get_srcSystem() for rec in read_tlog(res.run_dir / "mav.tlog")}
    assert sysids <= {1, 2, 3, 255}, sysids
    counters = r.relay.counters()
    assert counters["green"].injected_to_gcs >= 10_000
    run_files_ok(res)
    for i in range(3):
        st = r.fleet.status(i)
        assert not st.armed and st.landed, st


@pytest.mark.parametrize("victim", ["green", "blue"])
def test_a_short_cut_of_one_vehicle_touches_no_other(rig, victim):
    """A 0.9 s cut (both ways) of one vehicle: nobody leaves OFFBOARD, no link is called lost,
    and the other vehicles' setpoints keep coming (no pause over ``GAP_LIMIT_S``). At 2x so that
    a period (50 ms of vehicle time) is 25 ms of wall time, above this machine's usual jitter."""
    r = rig(speedup=GAP_SPEEDUP)
    r.start()
    r.planning_at(PLAN_AT_S)
    t0 = r.fleet_time_s()
    r.relay.cut(victim, seconds=0.9, clock="vehicle")
    wait_for(lambda: bool(r.relay.events("cut_end")), 30.0, f"the end of {victim}'s cut")
    r.planning_at(r.watch.plan_t_s + 1.0)
    t1 = r.fleet_time_s()
    assert not r.runner.faults and all(lk.link_losses == 0 for lk in r.runner.links)
    for i, v in enumerate(r.mission.vehicles):
        assert r.fleet.status(i).mode == "OFFBOARD", (v.name, r.fleet.status(i))
        if v.name != victim:
            gap = max_gap_s(r.link(v.name).setpoint_times_s, t0, t1)
            assert gap <= GAP_LIMIT_S, f"{v.name}'s setpoints paused {gap:.3f} s"
    r.runner.interrupt()  # orderly stop: every vehicle lands
    res = r.finish()
    assert "interrupted" in res.reason
    for i in range(3):
        st = r.fleet.status(i)
        assert st.landed and not st.armed, st


@pytest.mark.parametrize("victim", ["green", "blue"])
def test_a_vehicle_lost_for_good_is_detected_and_the_others_land(rig, victim):
    """Green is the first heard (the old reference clock); blue one of the others. Detected
    within link_loss_s + 0.5 s of the cut, the others land (policy land), exit 1, files."""
    r = rig()
    r.start()
    r.planning_at(PLAN_AT_S)
    t_cut = r.fleet_time_s()
    r.relay.cut(victim, seconds=None)
    res = r.finish()
    assert not res.ok
    assert [f.name for f in res.faults] == [victim] and res.faults[0].kind == LINK_LOSS
    link = r.link(victim)
    assert link.lost_at_s is not None
    delay = link.lost_at_s - t_cut
    loss_s = r.mission.timeouts.link_loss_s
    assert loss_s - 0.2 <= delay <= loss_s + 0.5, f"detected {delay:.2f} s after the cut"
    run_files_ok(res)
    for i, v in enumerate(r.mission.vehicles):
        st = r.fleet.status(i)
        if v.name == victim:  # out of reach: its own failsafe (offboard loss) has it
            assert st.counters["failsafes"] >= 1, st
            assert (st.landed and not st.armed) or st.mode in ("AUTO.RTL", "AUTO.LAND"), st
        else:
            assert st.landed and not st.armed, (v.name, st)
    assert any(victim in line and "unreachable" in line for line in res.failsafe), res.failsafe


def test_continue_without_a_cut_vehicle_and_land_it_once_heard_again(rig):
    """Policy continue: blue cut for 4 s leaves the formation (link loss), the others finish
    it; blue, heard again, still gets its land command; exit 1 (a vehicle dropped out)."""
    r = rig(failsafe={"link_loss": "continue"})
    r.start()
    r.planning_at(PLAN_AT_S)
    r.relay.cut("blue", seconds=4.0, clock="vehicle")
    res = r.finish()
    assert not res.ok and res.reason.startswith("formation flown without blue"), res.reason
    assert res.first_formed_s is not None  # green and yellow formed
    assert [f.name for f in res.faults] == ["blue"]
    sent = [
        rec
        for rec in read_tlog(res.run_dir / "mav.tlog")
        if rec.msg.get_type() == "COMMAND_LONG"
        and rec.msg.command == 21
        and rec.msg.target_system == 3
    ]
    assert sent, "blue never got a land command"
    for i in range(3):
        st = r.fleet.status(i)
        assert st.landed and not st.armed, st
    run_files_ok(res)


def test_a_forced_disarm_from_another_system_is_noticed_at_once(rig):
    """MAV_CMD_COMPONENT_ARM_DISARM 0 / 21196 from system 200: the vehicle falls; the ground
    station notices within one heartbeat plus one planning period and lands the others."""
    r = rig()
    r.start()
    r.planning_at(PLAN_AT_S)
    t_inject = r.watch.plan_t_s
    r.relay.inject("yellow", "disarm", 1, target="vehicle")
    res = r.finish()
    assert not res.ok
    assert [f.name for f in res.faults] == ["yellow"] and res.faults[0].kind == VEHICLE_FAULT
    assert "disarmed" in res.faults[0].reason
    assert res.faults[0].t_s - t_inject <= 1.0 + 0.05 + 0.3  # heartbeat 1 Hz + a tick + slack
    for i in (0, 2):
        st = r.fleet.status(i)
        assert st.landed and not st.armed, st
    run_files_ok(res)


def test_the_emulator_killed_mid_flight_ends_the_run(rig):
    r = rig()
    r.start()
    r.planning_at(PLAN_AT_S)
    r.fleet.emulator.stop()
    res = r.finish()
    # ended by itself (``finish`` only waits), on link loss: the CLI's exit 1
    assert not res.ok and {f.kind for f in res.faults} == {LINK_LOSS}
    assert not res.invalid and "interrupted" not in res.reason, res.reason
    run_files_ok(res)
    summary = json.loads((res.run_dir / "summary.json").read_text())
    assert set(summary["vehicles"]) == {"green", "yellow", "blue"}


def test_policy_hold_leaves_the_others_holding(rig):
    """failsafe.link_loss: hold - the vehicle cut for good is left to its own failsafe, the
    others hover in PX4 Hold (AUTO.LOITER) when the run ends (exit 1)."""
    r = rig(failsafe={"link_loss": "hold"})
    r.start()
    r.planning_at(PLAN_AT_S)
    r.relay.cut("yellow", seconds=None)
    res = r.finish()
    assert not res.ok and [f.name for f in res.faults] == ["yellow"]
    for i, v in enumerate(r.mission.vehicles):
        if v.name != "yellow":
            st = r.fleet.status(i)
            assert st.mode == "AUTO.LOITER" and st.armed and not st.landed, (v.name, st)
    assert any(line == "green: holding" for line in res.failsafe), res.failsafe

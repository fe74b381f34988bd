"""The MAVSDK backend (``links/mavsdk_link.py``) against the emulator over real loopback UDP.

From the bottom up: the pure edge functions (connection forms, refusal mapping), the link flying
three emulated PX4 vehicles directly (each in its own thread, as the runner calls it), the
vehicle's refusals with its own MAV_RESULT, a lost-ack timeout and link loss, then experiment 1
(``missions/v_formation.yaml`` with every vehicle on ``link: mavsdk``) through the runner.

Speedup 4: the emulator, the ground station and MAVSDK's threads share two cores here. At 10x the
link thread falls behind (setpoint gaps up to 0.5 s of vehicle time) and the time to formation
leaves the 10 % band around the offline simulator's. See docs/ground-station.md.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from fcdapf_mav.emulator import emulated_vehicles
from fcdapf_mav.gcs.clock import ScaledClock, SourceClock
from fcdapf_mav.gcs.errors import CommandRefused, CommandTimeout, LinkError
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint, make_link
from fcdapf_mav.gcs.links.mavsdk_link import MavsdkLink, pymavlink_form, refusal
from fcdapf_mav.gcs.mission import Mission
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.logs import TlogWriter, read_tlog

from .conftest import LOCKSTEP_PACE, Flight, Script, fly, load, mission_doc

SPEEDUP = 4.0
TARGETS = [(6.0, 0.0, -5.0), (0.0, 6.0, -4.0), (-5.0, -3.0, -6.0)]
MASK_POSITION = 0x09F8
MASK_POSITION_VELOCITY = 0x09C0


def _config(name: str, connection: str, sysid: int | None, **kw) -> LinkConfig:
    return LinkConfig(name=name, connection=connection, sysid=sysid, **kw)


# --------------------------------------------------------------------------- pure edge functions
@pytest.mark.parametrize(
    ("given", "expected"),
    [
        ("udpin://127.0.0.1:14540", "udpin:127.0.0.1:14540"),
        ("udpin://:14540", "udpin:0.0.0.0:14540"),
        ("udp://:14540", "udpin:0.0.0.0:14540"),
        ("udpout://10.0.0.2:14550", "udpout:10.0.0.2:14550"),
        ("tcpout://127.0.0.1:5760", "tcp:127.0.0.1:5760"),
        ("tcpin://0.0.0.0:5760", "tcpin:0.0.0.0:5760"),
        ("serial:///dev/ttyACM0:57600", "/dev/ttyACM0,57600"),
        ("udpin:127.0.0.1:14540", "udpin:127.0.0.1:14540"),
        ("/dev/ttyUSB0,921600", "/dev/ttyUSB0,921600"),
    ],
)
def test_connection_strings_in_either_form(given: str, expected: str) -> None:
    assert pymavlink_form(given) == expected


@pytest.mark.parametrize("bad", ["udpin://127.0.0.1", "serial:///dev/ttyACM0", "tcpout://h:x"])
def test_bad_mavsdk_urls_name_the_url(bad: str) -> None:
    with pytest.raises(ValueError, match=r"expected \w+://"):
        pymavlink_form(bad)


def test_refusal_mapping_prefers_the_vehicles_own_result() -> None:
    arm = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    e = refusal("v", 400, "arm", "COMMAND_DENIED", [arm], [1], 2.0)
    assert isinstance(e, CommandRefused) and (e.command, e.result, e.params) == (400, 1, arm)
    assert "MAV_RESULT_TEMPORARILY_REJECTED (1)" in str(e) and "MAVSDK COMMAND_DENIED" in str(e)
    e = refusal("v", 176, "switch to OFFBOARD", "COMMAND_DENIED", [arm], [5, 2], 2.0)
    assert isinstance(e, CommandRefused) and e.result == 2  # IN_PROGRESS skipped
    e = refusal("v", 21, "land", "TIMEOUT", [arm] * 4, [], 2.0)
    assert isinstance(e, CommandTimeout) and e.attempts == 4 and "of 2 s each" in str(e)
    e = refusal("v", 400, "arm", "NO_SYSTEM", [], [], 2.0)
    assert isinstance(e, LinkError) and "NO_SYSTEM" in str(e)
    e = refusal("v", 21, "land", "COMMAND_DENIED_NOT_LANDED", [], [], 2.0)
    assert isinstance(e, CommandRefused) and e.result == 1 and "no COMMAND_ACK" in str(e)


def test_make_link_selects_the_backend_and_opens_nothing() -> None:
    cfg = _config("v1", "udpin://127.0.0.1:1", 1)
    link = make_link("mavsdk", cfg, ScaledClock(1.0), None, SetpointGuard())
    assert isinstance(link, MavsdkLink)
    assert link.transport == "udpin:127.0.0.1:1" and link._transport is None and link._sdk is None
    assert link.dialect.name == "px4"
    link.stop()  # idempotent before start
    with pytest.raises(ValueError, match="PX4 only"):
        MavsdkLink(_config("v1", "udpin:127.0.0.1:1", 1, dialect="ardupilot"), ScaledClock(1.0))


# --------------------------------------------------------------------------- direct flights
def _fly(
    link: MavsdkLink, target: tuple[float, float, float], with_velocity: bool, hold_first: bool
) -> np.ndarray:
    """connect -> armable -> arm -> takeoff 5 m -> offboard -> ``target`` [-> hold] -> land.

    Returns the reached point (local NED, m)."""
    link.start()
    s = link.wait_heartbeat(10.0)
    assert s.mode == "AUTO.LOITER" and s.autopilot == 12
    link.request_telemetry()
    link.wait_armable(20.0)
    link.arm()
    link.takeoff(5.0, 30.0)
    assert -link.state().pos_ned_m[2] >= 4.5  # takeoff returns within 10 % (0.5 m) of 5 m
    hold = link.state().pos_ned_m.copy()
    hold[2] = -5.0
    link.start_offboard(hold, 3.0)
    assert link.state().mode == "OFFBOARD"
    goal = np.array(target)
    vel = np.zeros(3) if with_velocity else None
    assert link.set_setpoint(Setpoint(goal, vel)) == ""
    link._wait("the target", lambda: np.linalg.norm(link.state().pos_ned_m - goal) < 0.3, 40.0)
    reached = link.state().pos_ned_m.copy()
    link.send_text(f"fcdapf: {link.config.name} reached")
    if hold_first:
        link.hold()
        assert link.state().mode == "AUTO.LOITER" and not link.streaming
    link.land(60.0)
    return reached


@pytest.mark.timeout(60)
def test_three_vehicles_fly_directly_and_the_tlog_has_both_directions(tmp_path: Path) -> None:
    with emulated_vehicles(n=3, speedup=SPEEDUP) as fleet:
        emu = fleet.emulator
        clock = SourceClock(lambda: emu.time_s, SPEEDUP)
        tlog = TlogWriter(tmp_path / "mav.tlog").open()
        links = [
            MavsdkLink(_config(f"v{i + 1}", url, i + 1), clock, tlog)
            for i, url in enumerate(fleet.mavsdk_urls)
        ]
        try:
            with ThreadPoolExecutor(max_workers=3) as pool:
                futs = [
                    pool.submit(_fly, link, TARGETS[i], i == 1, i == 2)
                    for i, link in enumerate(links)
                ]
                reached = [f.result() for f in futs]
        finally:
            for link in links:
                link.stop()
            tlog.close()
        for i, target in enumerate(TARGETS):
            assert math.dist(reached[i], target) < 0.3
            st = fleet.status(i)
            # landed and disarmed, PX4 reads Hold again (measured on PX4 SITL)
            assert not st.armed and st.landed and st.mode == "AUTO.LOITER"
            assert abs(st.pos_ned_m[2]) < 0.05
            assert math.dist(st.pos_ned_m[:2], target[:2]) < 1.0
            assert not links[i].state().armed and links[i].state().link_ok
    recs = list(read_tlog(tmp_path / "mav.tlog"))
    for i, link in enumerate(links):
        sid = i + 1
        mine = [r for r in recs if r.msg.get_srcSystem() == sid]
        assert sum(r.msg.get_type() == "HEARTBEAT" for r in mine) >= 10
        acks = {(r.msg.command, r.msg.result) for r in mine if r.msg.get_type() == "COMMAND_ACK"}
        assert {(400, 0), (22, 0), (176, 0), (21, 0), (511, 0)} <= acks
        sent = [
            r
            for r in recs
            if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and r.msg.target_system == sid
        ]
        assert len(sent) == link.setpoints_sent
        assert {r.msg.get_srcSystem() for r in sent} == {255}
        assert {r.msg.coordinate_frame for r in sent} == {1}
        masks = {r.msg.type_mask for r in sent}
        assert masks == ({MASK_POSITION, MASK_POSITION_VELOCITY} if i == 1 else {MASK_POSITION})
        # the stream runs at setpoint_hz (20) of *vehicle* time: MAVSDK's own 20 Hz of wall time
        # would reach the vehicle at 20 / 4 = 5 Hz. Asserted: well above that, between OFFBOARD
        # acknowledged and the next mode command (hold or land). How close to 20 Hz it stays on a
        # loaded machine is a speed figure, benchmarks/bench_gcs.py's, not this test's.
        t = np.array([r.t_unix_s for r in sent])
        on = min(
            r.t_unix_s
            for r in mine
            if r.msg.get_type() == "COMMAND_ACK" and r.msg.command == 176 and r.msg.result == 0
        )
        off = min(
            r.t_unix_s
            for r in recs
            if r.msg.get_type() == "COMMAND_LONG"
            and r.msg.target_system == sid
            and r.msg.command in (21, 176)
            and r.t_unix_s > on
        )
        inside = t[(t >= on) & (t <= off)]
        assert len(inside) / (off - on) >= 10.0, (len(inside), off - on)
        assert np.diff(inside).max() < 1.0  # vehicle s: no gap PX4 counts as offboard loss
        rates = [
            r.msg
            for r in recs
            if r.msg.get_type() == "COMMAND_LONG"
            and r.msg.command == 511
            and r.msg.target_system == sid
        ]
        hz = link.config.telemetry_hz["LOCAL_POSITION_NED"]
        assert any(m.param1 == 32 and m.param2 == pytest.approx(1e6 / hz) for m in rates)
        assert any(m.param1 == 31 and m.param2 == -1 for m in rates)  # ATTITUDE_QUATERNION off
        texts = [r.msg.text for r in recs if r.msg.get_type() == "STATUSTEXT"]
        assert f"fcdapf: v{sid} reached" in texts


@pytest.mark.timeout(60)
def test_refusals_carry_the_vehicles_result_code() -> None:
    with emulated_vehicles(n=2, speedup=SPEEDUP, refuse_arm=(1,), refuse_offboard=(2,)) as fleet:
        emu = fleet.emulator
        clock = SourceClock(lambda: emu.time_s, SPEEDUP)
        a, b = (
            MavsdkLink(_config(f"v{i + 1}", url, i + 1), clock)
            for i, url in enumerate(fleet.mavsdk_urls)
        )
        try:
            for link in (a, b):
                link.start()
                link.wait_heartbeat(10.0)
                link.wait_armable(20.0)
            with pytest.raises(CommandRefused) as exc:
                a.arm()
            assert (exc.value.command, exc.value.result) == (400, 1)
            assert exc.value.params[0] == 1.0
            assert str(exc.value).startswith("v1: arm (MAVSDK COMMAND_DENIED) refused")
            b.arm()
            b.takeoff(4.0, 30.0)
            with pytest.raises(CommandRefused) as exc:
                b.start_offboard(b.state().pos_ned_m.copy(), 3.0)
            assert (exc.value.command, exc.value.result) == (176, 1)
            assert "switch to OFFBOARD" in str(exc.value)
            assert "MAV_RESULT_TEMPORARILY_REJECTED (1)" in str(exc.value)
            b.land(60.0)  # the failsafe path still works
            assert not b.state().armed and fleet.status(1).landed
        finally:
            a.stop()
            b.stop()


@pytest.mark.timeout(30)
def test_lost_acks_time_out_and_a_silent_vehicle_is_a_lost_link(scripted) -> None:
    v = scripted(sysid=7, script=Script(drop_acks={21: 99})).start()
    link = MavsdkLink(
        _config("v7", v.connection, None, command_retries=3, link_loss_s=1.0), ScaledClock(1.0)
    )
    link.start()
    try:
        s = link.wait_heartbeat(3.0)
        assert s.sysid == 7 and s.link_ok
        with pytest.raises(CommandTimeout) as exc:
            link.land(5.0)
        assert exc.value.command == 21 and exc.value.attempts >= 3
        lands = [m for m in v.received if m.get_type() == "COMMAND_LONG" and m.command == 21]
        assert len(lands) == exc.value.attempts
        v.stop()
        link._wait("link loss", lambda: not link.state().link_ok, 3.0)
        assert link.clock.now_s() - link.state().heartbeat_t_s > 1.0
    finally:
        link.stop()
    link.stop()  # idempotent


# --------------------------------------------------------------------------- the runner
def _exp1(log_dir: Path, backend: str) -> Mission:
    """Experiment 1 exactly as the shared ``flights`` fixture flies it, on ``backend``."""
    doc = mission_doc("v_formation.yaml", "fcdapf")
    for v in doc["vehicles"]:
        v["link"] = backend
    mission = load(doc, log_dir)
    assert {v.link for v in mission.vehicles} == {backend}
    return mission


def _planning_setpoints(flight: Flight, sid: int) -> np.ndarray:
    """Vehicle times (s) of the SET_POSITION_TARGET_LOCAL_NED sent to ``sid`` while planning."""
    t0, t1 = flight.result.planning_vehicle_s
    epoch = flight.runner.tlog.start_epoch_s
    recs = read_tlog(flight.result.run_dir / "mav.tlog")
    t = np.array(
        [
            r.t_unix_s - epoch
            for r in recs
            if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and r.msg.target_system == sid
        ]
    )
    return t[(t >= t0) & (t <= t1)]


@pytest.mark.timeout(180)
def test_lockstep_experiment_1_on_mavsdk_matches_pymavlink_and_the_offline_simulator(
    tmp_path: Path,
) -> None:
    """The deterministic run: same mission, same numbers as the pymavlink backend flown the
    same way (MAVSDK's own threads and timers take the paced lockstep: a pacer outside planning,
    so the hold points at the planning start are where the paced take-off left them)."""
    from fcdapf_mav.planner.fleet_model import FleetModel
    from fcdapf_mav.planner.metrics import compute_metrics
    from fcdapf_mav.planner.sim import simulate

    ref = fly(
        _exp1(tmp_path / "ref", "pymavlink"), LOCKSTEP_PACE, lockstep=True, paced_lockstep=True
    )
    assert ref.result.ok, ref.result.reason
    flight = fly(_exp1(tmp_path, "mavsdk"), LOCKSTEP_PACE, lockstep=True)
    res = flight.result
    assert res.ok, res.reason
    assert res.first_formed_s == pytest.approx(ref.result.first_formed_s, abs=0.1)
    # the paced lockstep is not bit for bit (the take-off is paced by the wall clock, so the
    # hold points at the planning start vary): 9.78 and 10.06 m seen in two runs of one code
    assert res.min_separation_m == pytest.approx(ref.result.min_separation_m, abs=0.5)
    sc = flight.mission.scenario
    offline = compute_metrics(simulate(sc, model=FleetModel(sc.n)))
    assert offline.formed
    assert res.first_formed_s == pytest.approx(offline.first_formed_s, rel=0.10)
    for st in flight.statuses:
        assert not st.armed and st.landed


@pytest.mark.timeout(90)
def test_wall_clock_experiment_1_on_mavsdk(tmp_path: Path) -> None:
    """What ``fcdapf-gcs --mission ... --speedup 4`` does with every vehicle on MAVSDK."""
    flight = fly(_exp1(tmp_path, "mavsdk"), SPEEDUP)
    res, mission = flight.result, flight.mission
    assert res.ok, res.reason
    assert res.first_formed_s is not None
    summary = res.export.summary
    assert summary["separation"]["ok"]
    assert res.min_separation_m >= summary["separation"]["safety_distance_m"]
    recs = list(read_tlog(res.run_dir / "mav.tlog"))
    for sid, (v, st) in enumerate(zip(mission.vehicles, flight.statuses, strict=True), start=1):
        assert not st.armed and st.landed
        assert any(r.msg.get_type() == "HEARTBEAT" and r.msg.get_srcSystem() == sid for r in recs)
        assert summary["vehicles"][v.name]["final_distance_to_goal_m"] < mission.tolerance_m
        assert (res.run_dir / f"vehicle_{v.name}.csv").is_file()
        # paced in vehicle time while planning (MAVSDK's own 20 Hz of wall time would reach the
        # vehicle at 5 Hz), never stalled for long. MAVSDK's wall-clock re-send interleaves with
        # the link's stream, so intervals are not regular; how close to the nominal 20 Hz the
        # stream stays on a loaded machine is benchmarks/bench_gcs.py's figure.
        t = _planning_setpoints(flight, sid)
        dt = np.diff(t)
        assert len(t) / (t[-1] - t[0]) >= 10.0
        assert dt.max() < 1.0  # no gap PX4 counts as offboard loss (COM_OF_LOSS_T 1 s)

"""Experiment 1 (missions/v_formation.yaml) flown against the built-in emulator's ArduPilot
flavour (``emulator: {autopilot: ardupilot}``, a TCP server per vehicle) in lockstep, end to end.

The mission says ``autopilot: auto``: the ground station must pick the ArduPilot dialect from the
heartbeat (autopilot 3), switch to GUIDED before arming, take off with NAV_TAKEOFF param7 =
altitude, stream SET_POSITION_TARGET_LOCAL_NED in GUIDED, reach formation, land (LAND) and see
the vehicle disarm. Lockstep makes the run deterministic, so its time to formation is compared
with the same run on the PX4 flavour (shared with ``test_experiments.py``): the vehicle model and
controller are the same, only the autopilot's protocol differs.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from fcdapf_mav.logs import read_tlog

from .conftest import LOCKSTEP_PACE, Flight, fly, load, mission_doc

MISSION = "v_formation.yaml"
ALGORITHM = "fcdapf"
FIRST_FORMED_TOLERANCE = 0.10

AUTOPILOT_ARDUPILOT = 3
ARMED = 128
GUIDED, LAND = 4, 9
SET_MODE, ARM_DISARM, NAV_TAKEOFF, NAV_LAND = 176, 400, 22, 21
MAV_FRAME_LOCAL_NED = 1
GCS_SYSID = 255


@pytest.fixture(scope="module")
def ardupilot_flight(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    doc = mission_doc(MISSION, ALGORITHM, emulator={"autopilot": "ardupilot"})
    mission = load(doc, tmp_path_factory.mktemp("ardupilot-exp1"))
    assert mission.autopilot == "auto"  # the dialect must come from the heartbeat
    return fly(mission, LOCKSTEP_PACE, lockstep=True)


@pytest.fixture(scope="module")
def tlog(ardupilot_flight: Flight) -> list:
    return list(read_tlog(Path(ardupilot_flight.result.run_dir) / "mav.tlog"))


def test_ardupilot_flight_reaches_formation_like_px4(ardupilot_flight, flights):
    flight = ardupilot_flight
    res = flight.result
    assert res.ok, res.reason
    for link in flight.runner.links:
        assert link.dialect is not None and link.dialect.name == "ardupilot", link.config.name
    # same 12-state model and controller, same lockstep loop: the PX4 flavour's time
    px4 = flights.get(MISSION, ALGORITHM, lockstep=True).result
    assert px4.ok, px4.reason
    first = res.first_formed_s
    assert first == pytest.approx(px4.first_formed_s, rel=FIRST_FORMED_TOLERANCE), (
        f"ArduPilot {first} s vs PX4 {px4.first_formed_s} s"
    )
    assert res.export.summary["formation"]["first_formed_s"] == pytest.approx(first, abs=0.15)
    safety_m = flight.mission.scenario.params.min_separation_m
    assert res.min_separation_m >= safety_m
    sep = res.export.summary["separation"]
    assert sep["ok"] and sep["min_m"] >= safety_m, sep
    assert res.plan_ticks >= 20.0 * first
    for st in flight.statuses:  # landed in LAND, auto-disarmed, position targets all taken
        assert st.mode == "LAND" and not st.armed and st.landed and st.pos_ned_m[2] > -0.1, st
        assert st.counters["setpoints"] >= 20.0 * first, st.counters
        assert st.counters["setpoints_rejected"] == 0 and st.counters["setpoints_ignored"] == 0


@pytest.mark.parametrize("sysid", [1, 2, 3])
def test_tlog_shows_the_ardupilot_sequence(ardupilot_flight, tlog, sysid):
    def index(pred) -> int:
        for i, r in enumerate(tlog):
            if pred(r.msg):
                return i
        pytest.fail(f"vehicle {sysid}: nothing in the tlog matches {pred.__doc__}")

    def command(cmd: int, **params: float):
        def pred(m) -> bool:
            return (
                m.get_type() == "COMMAND_LONG"
                and m.target_system == sysid
                and m.command == cmd
                and all(getattr(m, k) == v for k, v in params.items())
            )

        pred.__doc__ = f"COMMAND_LONG {cmd} {params}"
        return pred

    def acked(cmd: int):
        def pred(m) -> bool:
            return (
                m.get_type() == "COMMAND_ACK"
                and m.get_srcSystem() == sysid
                and m.command == cmd
                and m.result == 0
            )

        pred.__doc__ = f"accepted COMMAND_ACK {cmd}"
        return pred

    heartbeats = [
        (i, r.msg)
        for i, r in enumerate(tlog)
        if r.msg.get_type() == "HEARTBEAT"
        and r.msg.get_srcSystem() == sysid
        and r.msg.get_srcComponent() == 1
    ]
    assert heartbeats and all(m.autopilot == AUTOPILOT_ARDUPILOT for _, m in heartbeats)

    guided = index(command(SET_MODE, param2=GUIDED))
    arm = index(command(ARM_DISARM, param1=1))
    alt_m = ardupilot_flight.mission.scenario.world.altitude_m
    takeoff = index(command(NAV_TAKEOFF, param7=alt_m))
    land = index(command(NAV_LAND))
    assert guided < index(acked(SET_MODE)) < arm < index(acked(ARM_DISARM)) < takeoff < land
    assert index(acked(NAV_TAKEOFF)) < land and index(acked(NAV_LAND)) > land
    # ArduPilot takes off from param7: no PX4 MIS_TAKEOFF_ALT
    assert not any(r.msg.get_type() == "PARAM_SET" for r in tlog)

    # armed in GUIDED from arming until the landing command; LAND, then disarmed at the end
    armed_modes = {m.custom_mode for i, m in heartbeats if m.base_mode & ARMED and i < land}
    assert armed_modes == {GUIDED}, armed_modes
    assert any(m.custom_mode == LAND and m.base_mode & ARMED for i, m in heartbeats if i > land)
    assert not heartbeats[-1][1].base_mode & ARMED and heartbeats[-1][1].custom_mode == LAND

    setpoints = [
        (i, r.msg)
        for i, r in enumerate(tlog)
        if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and r.msg.target_system == sysid
    ]
    first = ardupilot_flight.result.first_formed_s
    assert len(setpoints) >= 20.0 * first
    assert all(
        m.get_srcSystem() == GCS_SYSID and m.coordinate_frame == MAV_FRAME_LOCAL_NED
        for _, m in setpoints
    )
    assert all(takeoff < i < land for i, _ in setpoints)

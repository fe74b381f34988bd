"""Runs that stop early, against the real emulator over UDP: a vehicle refusing to arm or to
enter offboard (the emulator's ``refuse_arm`` / ``refuse_offboard`` test hooks, answering as PX4
or ArduPilot do), and an interrupt (the runner's ``interrupt()``, and SIGINT to a ``fcdapf-gcs``
process). Every run must end with every vehicle on the ground and disarmed, the message naming
the vehicle and its MAV_RESULT, and a complete flight record."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml

from fcdapf_mav.gcs.runner import Runner
from fcdapf_mav.logs import read_tlog

from .conftest import SPEEDUP, PhaseWatch, fly, load, mission_doc

NAV_LAND = 21


def _all_down(flight) -> None:
    for st in flight.statuses:
        assert not st.armed and st.landed and st.pos_ned_m[2] > -0.1, st


def _record_complete(run_dir: Path, n: int) -> list:
    for f in ("mav.tlog", "summary.json", "trajectory.png"):
        assert (run_dir / f).is_file(), f
    summary = json.loads((run_dir / "summary.json").read_text())
    assert len(summary["vehicles"]) == n
    return list(read_tlog(run_dir / "mav.tlog"))


@pytest.mark.parametrize(
    ("autopilot", "result", "attempts"),
    [
        # PX4 says "try again later": retried every second until timeouts.armable_s (20 s)
        ("px4", "MAV_RESULT_TEMPORARILY_REJECTED (1)", "arm after "),
        ("ardupilot", "MAV_RESULT_FAILED (4)", "arm refused"),
    ],
)
def test_arm_refused_stops_the_run_and_the_others_land(tmp_path, autopilot, result, attempts):
    doc = mission_doc("v_formation.yaml", emulator={"autopilot": autopilot})
    doc["timeouts"]["armable_s"] = 20
    flight = fly(load(doc, tmp_path), refuse_arm=(2,))
    res = flight.result
    assert not res.ok
    assert res.reason.startswith(f"yellow: {attempts}"), res.reason
    assert "refused: MAV_CMD_COMPONENT_ARM_DISARM (400)" in res.reason
    assert result in res.reason
    if autopilot == "px4":  # between 18 and 20 attempts, one a second
        tries = int(res.reason.split("arm after ")[1].split()[0])
        assert 15 <= tries <= 20, res.reason
    else:  # ArduPilot says why
        assert res.reason.endswith("; the vehicle said 'PreArm: Check failed'"), res.reason
    _all_down(flight)
    assert not flight.statuses[1].armed
    _record_complete(res.run_dir, 3)


def test_an_arm_rejected_for_a_while_is_retried_and_the_formation_flies(tmp_path):
    """PX4 SIH answers TEMPORARILY_REJECTED while its heading estimate settles, after reporting
    its pre-arm checks passed: the arm is tried again until the vehicle takes it."""
    flight = fly(
        load(mission_doc("v_formation.yaml"), tmp_path), refuse_arm=(1, 3), refuse_arm_until_s=8.0
    )
    assert flight.result.ok, flight.result.reason
    assert flight.result.first_formed_s is not None
    recs = _record_complete(flight.result.run_dir, 3)
    arm_acks = {
        sid: [
            r.msg.result
            for r in recs
            if r.msg.get_type() == "COMMAND_ACK"
            and r.msg.command == 400
            and r.msg.get_srcSystem() == sid
        ]
        for sid in (1, 2, 3)
    }
    for sid in (1, 3):  # rejected at least once, then accepted
        assert arm_acks[sid][0] == 1 and arm_acks[sid][-1] == 0, arm_acks
    assert arm_acks[2][0] == 0, arm_acks


def test_offboard_refused_stops_the_run_and_the_others_land(tmp_path):
    flight = fly(load(mission_doc("v_formation.yaml"), tmp_path), refuse_offboard=(3,))
    res = flight.result
    assert not res.ok
    assert res.reason == (
        "blue: switch to OFFBOARD refused: MAV_CMD_DO_SET_MODE (176) answered "
        "MAV_RESULT_TEMPORARILY_REJECTED (1)"
    )
    _all_down(flight)
    recs = _record_complete(res.run_dir, 3)
    # blue had climbed: the failsafe landed every vehicle with NAV_LAND
    for sid in (1, 2, 3):
        assert any(
            r.msg.get_type() == "COMMAND_LONG"
            and r.msg.command == NAV_LAND
            and r.msg.target_system == sid
            for r in recs
        ), sid


def test_interrupt_while_planning_lands_everyone(tmp_path):
    watch = PhaseWatch()
    runner = Runner(load(mission_doc("v_formation.yaml"), tmp_path), speedup=SPEEDUP, status=watch)
    stopper = threading.Thread(target=lambda: watch.planning.wait(120) and runner.interrupt())
    stopper.start()
    res = runner.run()
    stopper.join()
    assert not res.ok and res.reason == "interrupted (Ctrl-C / SIGTERM)"
    emu = runner.emulator.emulator
    for i in range(3):
        st = emu.vehicle_status(i)
        assert not st.armed and st.landed, st
    recs = _record_complete(res.run_dir, 3)
    texts = [str(r.msg.text) for r in recs if r.msg.get_type() == "STATUSTEXT"]
    assert any(t.startswith("fcdapf: planning start") for t in texts)
    assert any(t.startswith("fcdapf: planning end") for t in texts)
    for sid in (1, 2, 3):
        last_hb = [
            r.msg
            for r in recs
            if r.msg.get_type() == "HEARTBEAT"
            and r.msg.get_srcSystem() == sid
            and r.msg.get_srcComponent() == 1
        ][-1]
        assert not last_hb.base_mode & 128  # the log ends with the vehicle disarmed


def test_sigint_to_the_cli_is_an_orderly_stop(tmp_path):
    doc = mission_doc("v_formation.yaml", log={"dir": str(tmp_path / "runs")})
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump(doc))
    exe = Path(sys.executable).with_name("fcdapf-gcs")
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        [str(exe), "--mission", str(mission), "--speedup", str(SPEEDUP), "--run-dir", str(run_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = []
        for line in proc.stdout:  # not a TTY: plain lines; the first table line opens planning
            lines.append(line)
            if line.startswith("[plan]"):
                break
        else:
            pytest.fail("no planning line: " + "".join(lines) + proc.stderr.read())
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()  # closes the pipes (else their warnings fail a later test)
    assert proc.returncode == 130, err
    assert "signal SIGINT: orderly stop" in out
    assert "fcdapf-gcs: interrupted" in err
    recs = _record_complete(run_dir, 3)
    for sid in (1, 2, 3):
        assert any(
            r.msg.get_type() == "COMMAND_LONG"
            and r.msg.command == NAV_LAND
            and r.msg.target_system == sid
            for r in recs
        )
        last_hb = [
            r.msg
            for r in recs
            if r.msg.get_type() == "HEARTBEAT"
            and r.msg.get_srcSystem() == sid
            and r.msg.get_srcComponent() == 1
        ][-1]
        assert not last_hb.base_mode & 128

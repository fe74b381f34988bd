"""A start that fails (silent simulator, one that dies, Ctrl-C) stops what it started and says why.

Stand-in ``px4`` processes (``conftest.write_recorder``) that never send a HEARTBEAT or exit at
once; the launcher itself is the real one. They bind the fixed SITL ports: real-SITL lock held.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from .conftest import (
    StartForeground,
    processes_of_run,
    read_run,
    records,
    run_script,
    script_env,
    write_recorder,
)

pytestmark = pytest.mark.usefixtures("sitl_lock")


def px4_build(root: Path) -> Path:
    build = root / "build" / "px4_sitl_default"
    write_recorder(build / "bin" / "px4", "px4")
    (build / "bin" / "px4-param").symlink_to("px4")
    (build / "etc" / "init.d-posix" / "airframes").mkdir(parents=True)
    (build / "etc" / "init.d-posix" / "rcS").write_text("#!/bin/sh\n")
    (build / "etc" / "init.d-posix" / "airframes" / "10040_sihsim_quadx").write_text("#!/bin/sh\n")
    return build


def test_silent_instances_time_out_with_their_names_and_logs(tmp_path: Path) -> None:
    build = px4_build(tmp_path)
    state = tmp_path / "state"
    record_dir = tmp_path / "records"
    record_dir.mkdir()
    env = script_env(PX4_BUILD_DIR=str(build), RECORD_DIR=str(record_dir), RECORDER_MODE="silent")
    out = run_script("px4", ["--timeout", "3", "--state", str(state)], env, timeout_s=90)
    assert out.returncode == 1, out.stdout + out.stderr
    said = out.stdout + out.stderr
    assert "no HEARTBEAT within 3 s from PX4 instance 0 (sysid 1, udp 14540)" in said
    assert "PX4 instance 2 (sysid 3, udp 14542)" in said
    assert f"---- last lines of {state}/0/console.log" in said
    assert len(records(record_dir)) == 3
    run = read_run(state)
    assert run["status"] == "failed"
    assert processes_of_run(run["run_id"]) == []


def test_an_instance_that_dies_at_start_is_reported_and_the_rest_stopped(tmp_path: Path) -> None:
    build = px4_build(tmp_path)
    state = tmp_path / "state"
    record_dir = tmp_path / "records"
    record_dir.mkdir()
    env = script_env(PX4_BUILD_DIR=str(build), RECORD_DIR=str(record_dir), RECORDER_MODE="exit:3")
    out = run_script("px4", ["1", "--state", str(state)], env, timeout_s=90)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "PX4 instance 0 exited with status 3" in out.stdout
    assert "stand-in: giving up" in out.stdout  # the instance's own last words (log tail)
    run = read_run(state)
    assert processes_of_run(run["run_id"]) == []


def test_ctrl_c_while_starting_stops_what_was_started(
    tmp_path: Path, start_foreground: StartForeground
) -> None:
    build = px4_build(tmp_path)
    state = tmp_path / "state"
    record_dir = tmp_path / "records"
    record_dir.mkdir()
    env = script_env(PX4_BUILD_DIR=str(build), RECORD_DIR=str(record_dir), RECORDER_MODE="silent")
    fg = start_foreground("px4", ["--state", str(state)], env)
    deadline = time.monotonic() + 60
    while len(records(record_dir)) < 3:  # all three started, none heard
        assert time.monotonic() < deadline, "".join(fg.output)
        time.sleep(0.1)
    run_id = read_run(state)["run_id"]
    fg.proc.send_signal(signal.SIGINT)
    assert fg.proc.wait(timeout=30) == 130
    fg.interrupt()  # collects the rest of the output
    said = "".join(fg.output)
    assert "interrupted (SIGINT)" in said and "stopped the instances started so far" in said
    assert processes_of_run(run_id) == []

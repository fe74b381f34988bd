"""The launch scripts boot real PX4 and ArduPilot SITL where the shipped missions expect them.

Against the reference binaries (``FCDAPF_SITL_DIR``) in a stand-in checkout of symlinks, exactly
as a user with a checkout runs them: the shipped mission as it stands, speed-up 10, boot only.
Over real MAVLink on loopback (pymavlink, the mission's own ``udpin`` ports) every instance's
HEARTBEAT arrives with sysid i+1 and its GLOBAL_POSITION_INT puts it at the mission start of
that vehicle; then the scripts stop everything (``--stop`` for PX4, Ctrl-C for ArduPilot) and
no process of the run is left.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from fcdapf_mav.geo import GeoPoint, geodetic_to_ned

from .conftest import (
    ROOT,
    StartForeground,
    mission_starts,
    processes_of_run,
    read_run,
    run_script,
    script_env,
)

pytestmark = [pytest.mark.sitl, pytest.mark.usefixtures("sitl_lock")]

HOME = GeoPoint(47.397742, 8.545594, 488.0)
"""The ``home`` (map origin) of both shipped *_sitl missions."""
START_TOLERANCE_M = 2.0
POSITION_SAMPLES = 5
"""GLOBAL_POSITION_INT messages with a position read per vehicle; the last one is judged."""
LINK_TIMEOUT_S = 30.0
MAV_DATA_STREAM_POSITION = 6


def first_message(conn: mavutil.mavfile, kind: str, sysid: int, timeout_s: float) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.5)
        if msg is not None and msg.get_srcSystem() == sysid:
            return msg
    pytest.fail(f"no {kind} from sysid {sysid} within {timeout_s:g} s", pytrace=False)


def position_ne_m(port: int, sysid: int, ask_for_streams: bool) -> tuple[float, float]:
    """(north, east) from the mission's home of the vehicle heard on ``udpin:127.0.0.1:port``.

    ArduPilot streams nothing but HEARTBEAT until asked, so ``ask_for_streams`` requests the
    position stream (again each second until it comes); PX4 streams it unasked.
    """
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    try:
        hb = first_message(conn, "HEARTBEAT", sysid, LINK_TIMEOUT_S)
        assert hb.get_srcSystem() == sysid
        samples = []
        deadline = time.monotonic() + LINK_TIMEOUT_S
        while len(samples) < POSITION_SAMPLES:
            assert time.monotonic() < deadline, f"sysid {sysid}: {len(samples)} positions"
            if ask_for_streams:
                conn.mav.request_data_stream_send(sysid, 1, MAV_DATA_STREAM_POSITION, 10, 1)
            msg = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1.0)
            if msg is not None and msg.get_srcSystem() == sysid and msg.lat != 0:
                samples.append(msg)
        last = samples[-1]
        north, east, _ = geodetic_to_ned(last.lat * 1e-7, last.lon * 1e-7, HOME.alt_m, HOME)
        return north, east
    finally:
        conn.close()


def check_at_mission_starts(
    starts: list[list[str]], ports: list[int], ask_for_streams: bool
) -> None:
    """Each instance i at ``starts[i]`` (rows of start_positions.py, read before the boot)."""
    for i, row in enumerate(starts):
        north, east = position_ne_m(ports[i], i + 1, ask_for_streams)
        want_north, want_east = float(row[3]), float(row[4])
        assert abs(north - want_north) < START_TOLERANCE_M, (i, north, want_north)
        assert abs(east - want_east) < START_TOLERANCE_M, (i, east, want_east)


def test_px4_sih_instances_boot_at_the_mission_starts(
    prebuilt: Path, checkouts: dict[str, Path], tmp_path: Path
) -> None:
    starts = mission_starts(ROOT / "missions" / "v_formation_px4_sitl.yaml", 3)
    state = tmp_path / "px4-state"
    env = script_env(
        PX4_DIR=str(checkouts["px4"]), LD_PRELOAD=str(prebuilt / "shim" / "bind_loopback.so")
    )
    run: dict[str, Any] = {}
    try:
        out = run_script("px4", ["--speedup", "10", "--state", str(state), "--detach"], env, 120)
        assert out.returncode == 0, out.stdout + out.stderr
        run = read_run(state)
        assert run["status"] == "ready"
        assert [(i["sysid"], i["port"]) for i in run["instances"]] == [
            (1, 14540),
            (2, 14541),
            (3, 14542),
        ]
        check_at_mission_starts(starts, [14540, 14541, 14542], ask_for_streams=False)
    finally:
        stopped = run_script("px4", ["--stop", "--state", str(state)], env, 60)
    assert stopped.returncode == 0, stopped.stdout + stopped.stderr
    assert processes_of_run(run["run_id"]) == []
    assert read_run(state)["status"] == "stopped"


def test_ardupilot_raw_instances_boot_at_the_mission_starts(
    prebuilt: Path, checkouts: dict[str, Path], tmp_path: Path, start_foreground: StartForeground
) -> None:
    starts = mission_starts(ROOT / "missions" / "v_formation_ardupilot_sitl.yaml", 3)
    state = tmp_path / "ardupilot-state"
    env = script_env(
        ARDUPILOT_DIR=str(checkouts["ardupilot"]),
        LD_PRELOAD=str(prebuilt / "shim" / "bind_loopback.so"),
    )
    fg = start_foreground("ardupilot", ["--speedup", "10", "--state", str(state)], env)
    fg.wait_ready(timeout_s=90)
    run = read_run(state)
    assert [(i["sysid"], i["port"]) for i in run["instances"]] == [
        (1, 14550),
        (2, 14560),
        (3, 14570),
    ]
    assert all("udpclient:127.0.0.1:" + str(i["port"]) in i["argv"] for i in run["instances"])
    check_at_mission_starts(starts, [14550, 14560, 14570], ask_for_streams=True)
    assert fg.interrupt() == 0, "".join(fg.output)  # Ctrl-C
    assert processes_of_run(run["run_id"]) == []
    assert read_run(state)["status"] == "stopped"

"""Bad input to the launch scripts gets one clear sentence and exit status 2, before anything runs.

The checkout trees here are only as complete as each check needs; no simulator is started (the
``px4`` files are never executed: every case fails before the first process would start).
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest

from .conftest import ROOT, run_script, script_env, write_recorder


def px4_build(
    px4_dir: Path, board: str, *, rcs: bool = True, airframe: str | None = "10040"
) -> Path:
    """``px4_dir/build/<board>`` with bin/px4 and, as asked, the ROMFS and the SIH airframe."""
    build = px4_dir / "build" / board
    write_recorder(build / "bin" / "px4", "px4")
    (build / "bin" / "px4-param").symlink_to("px4")
    posix = build / "etc" / "init.d-posix"
    (posix / "airframes").mkdir(parents=True)
    if rcs:
        (posix / "rcS").write_text("#!/bin/sh\n")
    if airframe is not None:
        (posix / "airframes" / f"{airframe}_sihsim_quadx").write_text("#!/bin/sh\n")
    (posix / "airframes" / "4001_gz_x500").write_text("#!/bin/sh\n")
    return build


def ardupilot_tree(root: Path, *, parm: bool = True) -> Path:
    binary = root / "build" / "sitl" / "bin" / "arducopter"
    binary.parent.mkdir(parents=True)
    binary.write_text("#!/bin/sh\nexit 1\n")
    binary.chmod(0o755)
    if parm:
        params = root / "Tools" / "autotest" / "default_params"
        params.mkdir(parents=True)
        (params / "copter.parm").write_text("FRAME_CLASS 1\n")
    return root


def fails(autopilot: str, args: list[str], env: dict[str, str], *expected: str) -> str:
    out = run_script(autopilot, args, env)
    assert out.returncode == 2, out.stdout + out.stderr
    for text in expected:
        assert text in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr  # one sentence, no traceback
    return out.stderr


def test_px4_without_a_checkout(tmp_path: Path) -> None:
    fails("px4", [], script_env(), "set PX4_DIR to your PX4-Autopilot checkout", "PX4_BUILD_DIR")
    gone = tmp_path / "nowhere"
    fails("px4", [], script_env(PX4_DIR=str(gone)), f"PX4_DIR={gone}: no such directory")


def test_px4_checkout_without_a_sitl_build(tmp_path: Path) -> None:
    (tmp_path / "build" / "px4_fmu-v6x_default").mkdir(parents=True)  # a hardware build only
    fails("px4", [], script_env(PX4_DIR=str(tmp_path)),
          f"no SITL build in {tmp_path}/build (looked for build/*/bin/px4)",
          "make px4_sitl_default")  # fmt: skip


def test_px4_several_builds_are_listed_and_one_can_be_picked(tmp_path: Path) -> None:
    px4_build(tmp_path, "px4_sitl_default", airframe=None)
    px4_build(tmp_path, "px4_sitl_sihlite")
    env = script_env(PX4_DIR=str(tmp_path))
    fails("px4", [], env, "has 2 SITL builds (px4_sitl_default, px4_sitl_sihlite)", "--board NAME")
    fails("px4", ["--board", "px4_sitl_nope"], env, "board px4_sitl_nope: no ",
          "SITL builds found in", "px4_sitl_default, px4_sitl_sihlite")  # fmt: skip
    # the picked board is checked on its own: this one lacks the SIH airframe
    fails("px4", ["--board", "px4_sitl_default"], {**env, "PX4_BOARD": "px4_sitl_sihlite"},
          "board px4_sitl_default: no SIH quadrotor airframe", "PX4 v1.14 or newer")  # fmt: skip


def test_px4_build_without_its_romfs(tmp_path: Path) -> None:
    build = px4_build(tmp_path, "px4_sitl_default", rcs=False)
    fails("px4", [], script_env(PX4_DIR=str(tmp_path)), f"no {build}/etc/init.d-posix/rcS")


def test_px4_state_dir_with_spaces(tmp_path: Path) -> None:
    build = px4_build(tmp_path, "px4_sitl_sihlite")
    state = tmp_path / "my state"
    fails("px4", ["--state", str(state)], script_env(PX4_BUILD_DIR=str(build)),
          "fails in a path with spaces")  # fmt: skip


def test_bad_mission_path(tmp_path: Path) -> None:
    build = px4_build(tmp_path, "px4_sitl_sihlite")
    missing = tmp_path / "missions" / "nope.yaml"
    env = script_env(PX4_BUILD_DIR=str(build))
    fails("px4", ["--mission", str(missing)], env, f"mission {missing}: no such file")
    fails("ardupilot", [], script_env(MISSION=str(missing)), f"mission {missing}: no such file")


def test_more_instances_than_the_mission_has(tmp_path: Path) -> None:
    build = px4_build(tmp_path, "px4_sitl_sihlite")
    fails("px4", ["4"], script_env(PX4_BUILD_DIR=str(build)), "no vehicle with sysid 4")


def test_mission_port_that_the_autopilot_does_not_use(tmp_path: Path) -> None:
    build = px4_build(tmp_path, "px4_sitl_sihlite")
    text = (ROOT / "missions" / "v_formation_px4_sitl.yaml").read_text()
    mission = tmp_path / "moved.yaml"
    mission.write_text(text.replace("udpin:127.0.0.1:14541", "udpin:127.0.0.1:14641"))
    fails("px4", ["--mission", str(mission)], script_env(PX4_BUILD_DIR=str(build)),
          "mission vehicle yellow (sysid 2) has connection 'udpin:127.0.0.1:14641'",
          "PX4 instance 1 sends to UDP 127.0.0.1:14541",
          'expected connection: "udpin:127.0.0.1:14541"')  # fmt: skip


def test_ardupilot_without_a_checkout_or_binary(tmp_path: Path) -> None:
    fails("ardupilot", [], script_env(), "set ARDUPILOT_DIR to your ardupilot checkout")
    fails("ardupilot", [], script_env(ARDUPILOT_DIR=str(tmp_path)),
          f"no {tmp_path}/build/sitl/bin/arducopter", "./waf configure --board sitl")  # fmt: skip
    lone = tmp_path / "bin" / "arducopter"
    lone.parent.mkdir()
    lone.write_text("#!/bin/sh\n")
    lone.chmod(0o755)
    fails("ardupilot", [], script_env(ARDUPILOT_BIN=str(lone)), "no copter parameter defaults",
          str(lone.parent / "default_params" / "copter.parm"))  # fmt: skip


def test_ardupilot_checkout_without_copter_defaults(tmp_path: Path) -> None:
    root = ardupilot_tree(tmp_path / "ardupilot", parm=False)
    fails("ardupilot", [], script_env(ARDUPILOT_DIR=str(root)), "no copter parameter defaults",
          "Tools/autotest/default_params/copter.parm")  # fmt: skip


def test_sim_vehicle_mode_needs_sim_vehicle_and_whole_speedups(tmp_path: Path) -> None:
    root = ardupilot_tree(tmp_path / "ardupilot")
    env = script_env(ARDUPILOT_DIR=str(root))
    fails("ardupilot", ["--sim-vehicle"], env, "Tools/autotest/sim_vehicle.py")
    fails("ardupilot", ["--sim-vehicle", "--speedup", "2.5"], env,
          "--speedup 2.5: sim_vehicle.py takes a whole number")  # fmt: skip
    fails("ardupilot", ["--speedup", "0"], env, "--speedup 0: expected a number in (0, 100]")


@pytest.mark.usefixtures("sitl_lock")
def test_busy_mission_port_names_its_holder(tmp_path: Path) -> None:
    build = px4_build(tmp_path, "px4_sitl_sihlite")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        squatter.bind(("127.0.0.1", 14541))
        err = fails("px4", ["--state", str(tmp_path / "state")],
                    script_env(PX4_BUILD_DIR=str(build)),
                    "udp 127.0.0.1:14541 (mission port of yellow, sysid 2) is in use by "
                    f"pid {os.getpid()} (",
                    "start the vehicles before the ground station")  # fmt: skip
    assert "14540" not in err and "14542" not in err  # only the busy one is named
    assert not (tmp_path / "state" / "0").exists()  # nothing was started


@pytest.mark.usefixtures("sitl_lock")
def test_busy_simulator_port_names_its_holder(tmp_path: Path) -> None:
    root = ardupilot_tree(tmp_path / "ardupilot")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as squatter:
        squatter.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        squatter.bind(("127.0.0.1", 5772))
        squatter.listen()
        fails("ardupilot", ["--state", str(tmp_path / "state")],
              script_env(ARDUPILOT_DIR=str(root)),
              "tcp 127.0.0.1:5772 (ArduPilot instance 1 SERIAL1) is in use by "
              f"pid {os.getpid()}")  # fmt: skip


def test_a_second_start_from_the_same_state_dir_is_refused(tmp_path: Path) -> None:
    build = px4_build(tmp_path, "px4_sitl_sihlite")
    state = tmp_path / "state"
    state.mkdir()
    ticks = int(Path(f"/proc/{os.getpid()}/stat").read_text().rsplit(")", 1)[1].split()[19])
    # a launcher (this test process stands in for it) still runs from that state dir
    (state / "run.json").write_text(
        json.dumps({"launcher_pid": os.getpid(), "launcher_start_ticks": ticks, "instances": []})
    )
    fails("px4", ["--state", str(state)], script_env(PX4_BUILD_DIR=str(build)),
          f"vehicles are already running from {state} (launcher pid {os.getpid()})",
          f"sitl/px4_sih.sh --stop --state {state}")  # fmt: skip

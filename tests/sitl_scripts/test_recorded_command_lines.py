"""What the launchers hand each simulator, recorded by stand-ins for ``px4`` and ``sim_vehicle.py``.

sim_vehicle.py (and MAVProxy) are not available here, so its command line is checked through a
stand-in that records its arguments and then sends the HEARTBEAT of the system id it was given
to the port it was told (``--out``), as sim_vehicle.py + MAVProxy would. The PX4 stand-in does
the same by PX4's own rule (``-i i``: sysid i+1 to 14540+i), which also exercises a build with
any board name and an airframe number found by name. The real binaries are tested in
``test_real_sitl_boot.py``. These bind the fixed SITL ports, so they hold the real-SITL lock.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import pytest

from .conftest import (
    ROOT,
    Foreground,
    StartForeground,
    mission_starts,
    processes_of_run,
    read_run,
    records,
    script_env,
    write_recorder,
)

PX4_MISSION = ROOT / "missions" / "v_formation_px4_sitl.yaml"
ARDUPILOT_MISSION = ROOT / "missions" / "v_formation_ardupilot_sitl.yaml"


def px4_standin(px4_dir: Path, board: str, airframe: int) -> Path:
    build = px4_dir / "build" / board
    write_recorder(build / "bin" / "px4", "px4")
    (build / "bin" / "px4-param").symlink_to("px4")
    airframes = build / "etc" / "init.d-posix" / "airframes"
    airframes.mkdir(parents=True)
    (build / "etc" / "init.d-posix" / "rcS").write_text("#!/bin/sh\n")
    (airframes / f"{airframe}_sihsim_quadx").write_text("#!/bin/sh\n")
    (airframes / "4001_gz_x500").write_text("#!/bin/sh\n")
    return build


def stop_and_check_nothing_left(fg: Foreground, state: Path) -> None:
    run_id = read_run(state)["run_id"]
    assert fg.interrupt() == 0, "".join(fg.output)
    assert "stopping the vehicles" in "".join(fg.output)
    assert processes_of_run(run_id) == []
    assert read_run(state)["status"] == "stopped"


@pytest.mark.usefixtures("sitl_lock")
def test_px4_instances_get_their_home_sysid_airframe_and_speed_factor(
    tmp_path: Path, start_foreground: StartForeground
) -> None:
    build = px4_standin(tmp_path / "PX4-Autopilot", "px4_sitl_mycustom", airframe=22040)
    state = tmp_path / "state"
    record_dir = tmp_path / "records"
    record_dir.mkdir()
    env = script_env(PX4_DIR=str(tmp_path / "PX4-Autopilot"), RECORD_DIR=str(record_dir))
    fg = start_foreground("px4", ["--speedup", "11.5", "--state", str(state)], env)
    fg.wait_ready(timeout_s=60)
    got = records(record_dir)
    expected = mission_starts(PX4_MISSION, 3)
    assert len(got) == 3
    for i, rec in enumerate(sorted(got, key=lambda r: r["argv"][2])):
        assert rec["argv"] == [str(build / "bin" / "px4"), "-i", str(i), "-d", str(build / "etc")]
        assert rec["cwd"] == str(state / str(i))
        lat, lon, alt = expected[i][:3]
        launched_with = {k: v for k, v in rec["env"].items() if k != "PX4_DIR"}
        assert launched_with == {
            "PX4_SIMULATOR": "sihsim",
            "PX4_SIM_MODEL": "sihsim_quadx",
            "PX4_SYS_AUTOSTART": "22040",  # the SIH airframe of this ROMFS, found by name
            "PX4_HOME_LAT": lat,
            "PX4_HOME_LON": lon,
            "PX4_HOME_ALT": alt,
            "PX4_SIM_SPEED_FACTOR": "11.5",
        }
    assert fg.output[-1].startswith("ready: 3 px4 SITL instance(s) up in ")
    stop_and_check_nothing_left(fg, state)
    said = "".join(fg.output)
    lines = [x for x in said.splitlines() if " sysid 2 " in x and "udpin" in x]
    assert len(lines) == 1, said
    line = lines[0]
    assert line.split()[:6] == ["yellow", "sysid", "2", "udpin:127.0.0.1:14541", "start", "N10"]
    assert f"stop with: Ctrl-C, or sitl/px4_sih.sh --stop --state {state}" in said


@pytest.mark.usefixtures("sitl_lock")
def test_px4_without_bc_gets_the_scaled_loss_timeouts_as_parameters(
    tmp_path: Path, start_foreground: StartForeground
) -> None:
    build = px4_standin(tmp_path / "PX4-Autopilot", "px4_sitl_default", airframe=10040)
    tools = tmp_path / "tools"  # a PATH with what the wrapper needs and no bc(1)
    tools.mkdir()
    for tool in ("dirname",):
        (tools / tool).symlink_to(f"/usr/bin/{tool}")
    record_dir = tmp_path / "records"
    record_dir.mkdir()
    env = script_env(PX4_BUILD_DIR=str(build), RECORD_DIR=str(record_dir), PATH=str(tools))
    fg = start_foreground("px4", ["1", "--speedup", "4", "--state", str(tmp_path / "s")], env)
    fg.wait_ready(timeout_s=60)
    (rec,) = records(record_dir)
    assert "bc(1) is missing" in "".join(fg.output)
    scaled = {k: v for k, v in rec["env"].items() if k.startswith("PX4_PARAM_")}
    # rcS's own products with bc: 10 s, 1 s, 1 s, 5 s times the speed factor
    assert scaled == {
        "PX4_PARAM_COM_DL_LOSS_T": "40",
        "PX4_PARAM_COM_RC_LOSS_T": "4",
        "PX4_PARAM_COM_OF_LOSS_T": "4",
        "PX4_PARAM_COM_OBC_LOSS_T": "20",
    }
    stop_and_check_nothing_left(fg, tmp_path / "s")


@pytest.mark.usefixtures("sitl_lock")
def test_sim_vehicle_gets_the_mission_port_sysid_home_and_goes_one_by_one(
    tmp_path: Path, start_foreground: StartForeground
) -> None:
    root = tmp_path / "ardupilot"
    script = write_recorder(root / "Tools" / "autotest" / "sim_vehicle.py", "sim_vehicle.py")
    binary = root / "build" / "sitl" / "bin" / "arducopter"  # sim_vehicle.py --no-rebuild runs it
    binary.parent.mkdir(parents=True)
    binary.write_text("#!/bin/sh\nexit 1\n")
    binary.chmod(0o755)
    state = tmp_path / "state"
    record_dir = tmp_path / "records"
    record_dir.mkdir()
    env = script_env(ARDUPILOT_DIR=str(root), RECORD_DIR=str(record_dir))
    args = ["--sim-vehicle", "--speedup", "10", "--sim-vehicle-args", "--no-rcin -f quad"]
    fg = start_foreground("ardupilot", [*args, "--state", str(state)], env)
    fg.wait_ready(timeout_s=90)
    got = records(record_dir)
    expected = mission_starts(ARDUPILOT_MISSION, 3)
    assert len(got) == 3
    for i, rec in enumerate(got):  # in start order
        lat, lon, alt = expected[i][:3]
        assert rec["argv"] == [
            str(script),
            "-v", "ArduCopter",
            "-I", str(i),
            "--sysid", str(i + 1),
            f"--custom-location={lat},{lon},{alt},0",
            "--speedup", "10",
            "-w",
            "--no-rebuild",
            "--no-extra-ports",
            "--out", f"127.0.0.1:{14550 + 10 * i}",
            "--mavproxy-args=--non-interactive",
            "--no-rcin", "-f", "quad",
        ]  # fmt: skip
        assert rec["cwd"] == str(state / str(i))
    run = read_run(state)["instances"]
    for before, after in itertools.pairwise(run):
        # sim_vehicle.py -I 0 kills running SITLs by name first: the next starts after it is up
        assert after["spawn_wall_s"] >= before["first_heartbeat_wall_s"]
    assert os.access(script, os.X_OK)
    stop_and_check_nothing_left(fg, state)

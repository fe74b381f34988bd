"""The real-SITL harness itself: visible skips, mission homes, the machine lock, boot failures
reported with the log, every process gone after the stop."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from pathlib import Path

import pytest

from .real_sitl import (
    LOCK_PATH,
    SITL_DIR_ENV,
    SitlError,
    booted,
    homes_arg,
    mission_homes,
)

ROOT = Path(__file__).resolve().parents[2]
PX4_MISSION = ROOT / "missions" / "v_formation_px4_sitl.yaml"


def test_without_sitl_dir_sitl_tests_are_skipped_with_the_reason() -> None:
    env = {k: v for k, v in os.environ.items() if k != SITL_DIR_ENV}
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-rs",
            "-m",
            "sitl",
            "-p",
            "no:cacheprovider",
            str(Path(__file__)),
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "SKIPPED" in out.stdout and "real SITL not available: set FCDAPF_SITL_DIR" in out.stdout
    assert " passed" not in out.stdout


def test_a_folder_without_the_scripts_is_named_in_the_skip_reason(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from .real_sitl import sitl_dir

    monkeypatch.setenv(SITL_DIR_ENV, str(tmp_path))
    directory, reason = sitl_dir()
    assert directory is None
    assert str(tmp_path) in reason and "start_px4.sh" in reason


def test_mission_homes_are_the_vehicle_starts_of_sysid_order() -> None:
    """Instance i boots at the start of the vehicle with sysid i + 1 (experiment 1: green at
    N95 E25, yellow at N10 E10, blue at N10 E95), back-projected onto the map exactly."""
    from fcdapf_mav.gcs.mission import load_mission
    from fcdapf_mav.geo import geo_to_ned

    homes = mission_homes(PX4_MISSION)
    mission = load_mission(PX4_MISSION)
    ned = [geo_to_ned(mission.home, lat, lon, alt) for lat, lon, alt in homes]
    assert [tuple(round(float(c), 6) for c in p) for p in ned] == [
        (95.0, 25.0, 0.0),
        (10.0, 10.0, 0.0),
        (10.0, 95.0, 0.0),
    ]
    assert homes_arg(homes).count(";") == 2


def test_bad_homes_are_refused_before_anything_starts() -> None:
    with pytest.raises(ValueError, match=r"homes\[1\]"):
        homes_arg([(47.0, 8.0, 400.0), (95.0, 8.0, 400.0)])


@pytest.mark.sitl
def test_boot_failure_fails_with_the_script_output(sitl_directory: Path, tmp_path: Path) -> None:
    """A start that cannot run (no python3 for its helper) raises with the script's words."""
    with pytest.raises(SitlError, match=r"python3 not found"):
        with booted(
            sitl_directory,
            "px4",
            [(47.397742, 8.545594, 488.0)],
            10.0,
            tmp_path,
            timeout_s=20,
            env={"SITL_PYTHON": "/nonexistent/python3"},
        ):
            pytest.fail("booted without its helper")


@pytest.mark.sitl
def test_px4_boots_at_its_home_holds_the_lock_and_stops_cleanly(
    sitl_directory: Path, tmp_path: Path
) -> None:
    from .mavclient import VehicleClient

    home = mission_homes(PX4_MISSION)[1]  # yellow, sysid 2's start, booted as instance 0
    with booted(sitl_directory, "px4", [home], 11.5, tmp_path) as fleet:
        assert fleet.connection_strings == ("udpin:127.0.0.1:14540",) and fleet.sysids == (1,)
        procs = list(fleet._procs)
        assert procs and all(p.alive() for p in procs)
        fd = os.open(LOCK_PATH, os.O_RDWR)
        try:  # another run cannot take the machine lock while this one runs
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
        c = VehicleClient(fleet.connection_strings[0])
        try:
            gp = c.recv("GLOBAL_POSITION_INT", 10.0)
            # within about a metre: PX4 SIH adds GPS noise (0.18 m off seen)
            assert (gp.lat / 1e7, gp.lon / 1e7) == pytest.approx(home[:2], abs=1e-5)
            ratio = fleet.speed_ratio(c.conn)
        finally:
            c.close()
        assert ratio > 2.0  # the speed factor is in force (about 10 at 11.5 on 2 cores)
    assert not any(p.alive() for p in procs)
    fd = os.open(LOCK_PATH, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # released
    finally:
        os.close(fd)

"""The SITL launch scripts start instance i where the mission puts the vehicle with sysid i+1."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITL = ROOT / "sitl"


def _starts(mission: str, n: int) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            sys.executable,
            str(SITL / "start_positions.py"),
            str(ROOT / "missions" / mission),
            str(n),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize(
    "mission", ["v_formation_px4_sitl.yaml", "v_formation_ardupilot_sitl.yaml"]
)
def test_instance_i_starts_at_the_start_of_sysid_i_plus_1(mission: str) -> None:
    out = _starts(mission, 3)
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines()]
    # experiment 1: green (sysid 1) at paper cell (25, 95) = N95 E25, yellow (10, 10), blue (95, 10)
    assert [(r[5], float(r[3]), float(r[4])) for r in rows] == [
        ("green", 95.0, 25.0),
        ("yellow", 10.0, 10.0),
        ("blue", 10.0, 95.0),
    ]
    lat0 = 47.397742
    assert float(rows[0][0]) > lat0 > float(rows[1][0]) - 1e-3  # 95 m north of home vs 10 m
    assert float(rows[2][1]) > float(rows[1][1])  # blue is east of yellow


def test_more_instances_than_vehicles_is_a_clear_error() -> None:
    out = _starts("v_formation_px4_sitl.yaml", 4)
    assert out.returncode == 2
    assert "no vehicle with sysid 4" in out.stderr


def test_px4_script_hands_each_instance_its_home(tmp_path: Path) -> None:
    """Against a stand-in PX4 build that records what it was started with (no PX4 here)."""
    build = tmp_path / "build" / "px4_sitl_default"
    (build / "bin").mkdir(parents=True)
    (build / "etc").mkdir()
    fake = build / "bin" / "px4"
    fake.write_text('#!/usr/bin/env bash\necho "$2 $PX4_HOME_LAT $PX4_HOME_LON $PX4_SIMULATOR"\n')
    fake.chmod(0o755)
    env = {**os.environ, "PX4_DIR": str(tmp_path), "PYTHON": sys.executable}
    out = subprocess.run(
        ["bash", str(SITL / "px4_sih.sh"), "3"], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    expected = [r.split() for r in _starts("v_formation_px4_sitl.yaml", 3).stdout.splitlines()]
    for i in range(3):
        got = (build / f"instance_{i}" / "out.log").read_text().split()
        assert got == [str(i), expected[i][0], expected[i][1], "sihsim"]

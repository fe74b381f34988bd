"""Instance i boots where the mission puts the vehicle with sysid i+1 (sitl/start_positions.py)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from .conftest import ROOT, SITL, mission_starts


@pytest.mark.parametrize(
    "mission", ["v_formation_px4_sitl.yaml", "v_formation_ardupilot_sitl.yaml"]
)
def test_instance_i_starts_at_the_start_of_sysid_i_plus_1(mission: str) -> None:
    rows = mission_starts(ROOT / "missions" / mission, 3)
    # experiment 1: green (sysid 1) at paper cell (25, 95) = N95 E25, yellow (10, 10), blue (95, 10)
    assert [(r[5], float(r[3]), float(r[4])) for r in rows] == [
        ("green", 95.0, 25.0),
        ("yellow", 10.0, 10.0),
        ("blue", 10.0, 95.0),
    ]
    lat0 = 47.397742
    assert float(rows[0][0]) > lat0 > float(rows[1][0]) - 1e-3  # 95 m north of home vs 10 m
    assert float(rows[2][1]) > float(rows[1][1])  # blue is east of yellow
    # 85 m east at 47.4 deg N is 85 / (6371000 cos(47.4 deg)) rad of longitude
    assert float(rows[2][1]) - float(rows[1][1]) == pytest.approx(0.0011293, abs=2e-7)


def test_more_instances_than_vehicles_is_a_clear_error() -> None:
    out = subprocess.run(
        [sys.executable, str(SITL / "start_positions.py"),
         str(ROOT / "missions" / "v_formation_px4_sitl.yaml"), "4"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 2
    assert "no vehicle with sysid 4" in out.stderr
    assert "start at most 3 instances" in out.stderr

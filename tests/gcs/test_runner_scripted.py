"""The runner end to end against scripted kinematic vehicles on real loopback UDP (wall time).

The scripted vehicles (``conftest.ScriptedVehicle``) fly straight at 5 m/s toward the streamed
setpoint in OFFBOARD: enough to exercise connect -> prepare -> plan -> formation -> land -> export
without the emulator. The emulator-backed experiments are in ``test_experiments.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from fcdapf_mav.gcs.mission import parse_mission
from fcdapf_mav.gcs.runner import Runner
from fcdapf_mav.logs import read_tlog
from fcdapf_mav.logs.csvout import read_vehicle_csv

from .conftest import Script

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _mission(vehicles, tmp_path: Path):
    doc = yaml.safe_load((MISSIONS / "v_formation.yaml").read_text())
    doc.pop("home")
    sc = doc["scenario"]
    # a short hop so the wall-time test stays quick: starts 8 m from the goals
    for v in sc["vehicles"]:
        gx, gy = v["goal_cells"]
        v["start_cells"] = [gx, gy - 8]
    sc["obstacles"] = {"static": []}
    doc["vehicles"] = [
        {"name": n, "sysid": v.sysid, "connection": v.connection}
        for n, v in zip(("green", "yellow", "blue"), vehicles, strict=True)
    ]
    doc["timeouts"] = {
        "heartbeat_s": 3,
        "armable_s": 3,
        "takeoff_s": 3,
        "mode_s": 2,
        "formation_s": 40,
        "land_s": 5,
        "command_ack_s": 0.3,
    }
    doc["flight"] = {"at_end": "land", "hold_s": 0.5}
    doc["log"] = {"dir": str(tmp_path)}
    return parse_mission(doc, "test.yaml")


def _vehicles(scripted, scripts=(None, None, None)):
    sc = yaml.safe_load((MISSIONS / "v_formation.yaml").read_text())["scenario"]
    out = []
    for k, (v, script) in enumerate(zip(sc["vehicles"], scripts, strict=True)):
        gx, gy = v["goal_cells"]
        out.append(scripted(sysid=k + 1, script=script, start_ne_m=(gy - 8.0, gx)).start())
    return out


@pytest.mark.timeout(90)
def test_scripted_fleet_reaches_formation_and_lands(scripted, tmp_path: Path):
    vehicles = _vehicles(scripted)
    mission = _mission(vehicles, tmp_path)
    res = Runner(mission, record_setpoint_times=True).run()
    assert res.ok, res.reason
    assert res.time_to_formation_s is not None and res.time_to_formation_s < 20
    assert all(not v.armed for v in vehicles)
    assert res.min_separation_m > 2.0
    summary = res.export.summary
    assert summary["formation"]["time_to_formation_s"] == pytest.approx(
        res.time_to_formation_s, abs=1.5
    )
    recs = list(read_tlog(res.run_dir / "mav.tlog"))
    for sid in (1, 2, 3):
        assert any(r.msg.get_type() == "HEARTBEAT" and r.msg.get_srcSystem() == sid for r in recs)
        sent = [
            r
            for r in recs
            if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and r.msg.target_system == sid
        ]
        name = mission.vehicles[sid - 1].name
        assert len(sent) == len(res.setpoint_times_s[name])
        assert summary["vehicles"][name]["setpoints"]["count"] == len(sent)
        cols = read_vehicle_csv(res.run_dir / f"vehicle_{name}.csv")
        n_local = sum(
            1
            for r in recs
            if r.msg.get_type() == "LOCAL_POSITION_NED" and r.msg.get_srcSystem() == sid
        )
        assert len(cols["t_s"]) == n_local
        # stream rate while planning: 20 Hz in wall = vehicle time here
        iv = summary["vehicles"][name]["setpoints"]["interval"]
        assert iv["p50_s"] == pytest.approx(0.05, abs=0.01)
    assert (res.run_dir / "trajectory.png").is_file()


@pytest.mark.timeout(60)
def test_refusal_stops_the_run_and_the_others_land(scripted, tmp_path: Path):
    vehicles = _vehicles(scripted, (None, Script(results={400: 1}), None))
    res = Runner(_mission(vehicles, tmp_path)).run()
    assert not res.ok
    assert "yellow: arm refused" in res.reason
    assert "MAV_RESULT_TEMPORARILY_REJECTED (1)" in res.reason
    assert not vehicles[1].armed
    for v in (vehicles[0], vehicles[2]):
        assert not v.armed  # landed and disarmed by the failsafe
        assert any(
            m.get_type() == "COMMAND_LONG" and m.command == 21 for m in v.received
        ) or not any(m.get_type() == "COMMAND_LONG" and m.command == 22 for m in v.received)
    assert (res.run_dir / "summary.json").is_file()

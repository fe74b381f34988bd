"""The flight record of a real run (experiment 1, fcdapf, built-in emulator over UDP): the .tlog
read back by pymavlink, the CSVs and summary against it, the rebuild from the .tlog alone, and
the setpoint stream while planning."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fcdapf_mav.gcs.cli import main as gcs_main
from fcdapf_mav.logs import read_tlog
from fcdapf_mav.logs.context import PLANNING_START_TEXT
from fcdapf_mav.logs.csvout import read_vehicle_csv

from .conftest import MISSIONS, SPEEDUP

NAME = "v_formation.yaml"


@pytest.fixture(scope="module")
def flight(flights):
    f = flights.get(NAME, "fcdapf", lockstep=False)
    assert f.result.ok, f.result.reason
    return f


@pytest.fixture(scope="module")
def records(flight):
    return list(read_tlog(flight.result.run_dir / "mav.tlog"))


def test_tlog_holds_every_heartbeat_and_setpoint(flight, records):
    res = flight.result
    assert res.run_dir.is_dir()
    for i, v in enumerate(flight.mission.vehicles):
        sid = i + 1
        hb = [
            r
            for r in records
            if r.msg.get_type() == "HEARTBEAT"
            and r.msg.get_srcSystem() == sid
            and r.msg.get_srcComponent() == 1
        ]
        # 1 Hz in vehicle time over the whole run: the emulator's heartbeats, all recorded
        span = hb[-1].t_unix_s - hb[0].t_unix_s
        assert len(hb) == pytest.approx(span + 1, abs=2)
        sent = [
            r
            for r in records
            if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and r.msg.target_system == sid
        ]
        assert len(sent) == len(res.setpoint_times_s[v.name]) > 0
        # each record's time stamp is the vehicle time it was sent at
        stamps = np.array([r.t_unix_s for r in sent])
        expect = np.array(res.setpoint_times_s[v.name])
        assert np.allclose(stamps - stamps[0], expect - expect[0], atol=1e-5)
        assert all(r.msg.get_srcSystem() == 255 and r.msg.coordinate_frame == 1 for r in sent)
    gcs_hb = [
        r for r in records if r.msg.get_type() == "HEARTBEAT" and r.msg.get_srcSystem() == 255
    ]
    assert gcs_hb and all(r.msg.type == 6 for r in gcs_hb)  # MAV_TYPE_GCS
    texts = [str(r.msg.text) for r in records if r.msg.get_type() == "STATUSTEXT"]
    assert sum(t.startswith(PLANNING_START_TEXT) for t in texts) == 3


def test_csv_and_summary_agree_with_the_tlog(flight, records):
    res = flight.result
    summary = json.loads((res.run_dir / "summary.json").read_text())
    assert summary == json.loads(json.dumps(res.export.summary))
    t0 = records[0].t_unix_s
    for i, v in enumerate(flight.mission.vehicles):
        sid = i + 1
        local = [
            r
            for r in records
            if r.msg.get_type() == "LOCAL_POSITION_NED" and r.msg.get_srcSystem() == sid
        ]
        cols = read_vehicle_csv(res.run_dir / f"vehicle_{v.name}.csv")
        assert len(cols["t_s"]) == len(local)
        # the emulator reports in the map frame: CSV position = LOCAL_POSITION_NED, same times
        k = len(local) // 2
        assert float(cols["t_s"][k]) == pytest.approx(local[k].t_unix_s - t0, abs=1e-5)
        assert float(cols["north_m"][k]) == pytest.approx(local[k].msg.x, abs=1e-4)
        assert float(cols["east_m"][k]) == pytest.approx(local[k].msg.y, abs=1e-4)
        vs = summary["vehicles"][v.name]
        n_sp = sum(
            1
            for r in records
            if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and r.msg.target_system == sid
        )
        assert vs["setpoints"]["count"] == n_sp and vs["setpoints"]["source"] == "gcs"
        goal = flight.mission.scenario.goals_ne_m[i]
        assert vs["goal_ne_m"] == pytest.approx(goal.tolist())
        assert vs["final_distance_to_goal_m"] < flight.mission.tolerance_m
        assert vs["energy_j"] > 0 and vs["energy_source"] == "BATTERY_STATUS"
        assert vs["link"]["heartbeats"] > 0 and vs["link"]["loss_ratio"] == 0.0
    form = summary["formation"]
    assert form["planning_start_source"] == "STATUSTEXT"
    # the runner judges on its planning ticks, the export on the .tlog's samples: in this
    # wall-clock run a late tick moves the runner's instant (lockstep runs agree within 0.15 s:
    # test_experiments)
    assert form["first_formed_s"] == pytest.approx(res.first_formed_s, abs=0.5)
    assert summary["separation"]["min_m"] >= 2.0
    png = res.run_dir / "trajectory.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def _rebuilt_equal(original: Path, rebuilt: Path, names: list[str]) -> None:
    for n in names:
        a = (original / f"vehicle_{n}.csv").read_text()
        b = (rebuilt / f"vehicle_{n}.csv").read_text()
        assert a == b, n
    sa = json.loads((original / "summary.json").read_text())
    sb = json.loads((rebuilt / "summary.json").read_text())
    sa.pop("source"), sb.pop("source")
    # the run's wall clock is the ground station's, not in the .tlog: no such section rebuilt
    assert "run" in sa and "run" not in sb
    sa.pop("run")
    assert sa == sb
    assert (rebuilt / "trajectory.png").stat().st_size > 10_000


def test_export_rebuilds_everything_from_the_tlog_alone(flight, tmp_path: Path):
    res = flight.result
    names = [v.name for v in flight.mission.vehicles]
    mission_file = tmp_path / "m.yaml"
    shutil.copy(MISSIONS / NAME, mission_file)
    # fcdapf-gcs export (in-process) ...
    only = tmp_path / "gcs"
    only.mkdir()
    shutil.copy(res.run_dir / "mav.tlog", only / "mav.tlog")
    assert gcs_main(["export", str(only), "--mission", str(mission_file)]) == 0
    _rebuilt_equal(res.run_dir, only, names)
    # ... and fcdapf-log export (the console script, a fresh process)
    only2 = tmp_path / "log"
    only2.mkdir()
    shutil.copy(res.run_dir / "mav.tlog", only2 / "mav.tlog")
    exe = Path(sys.executable).with_name("fcdapf-log")
    out = subprocess.run(
        [str(exe), "export", str(only2), "--mission", str(mission_file)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    _rebuilt_equal(res.run_dir, only2, names)


def test_setpoint_stream_while_planning(flight):
    """20 Hz in vehicle time per vehicle while planning: pushed by the planner each tick, re-sent
    by the link if a tick is late; never a gap PX4 would count as offboard loss."""
    res = flight.result
    t_start, t_end = res.planning_vehicle_s
    for name, times in res.setpoint_times_s.items():
        t = np.array(times)
        t = t[(t > t_start + 0.5) & (t < t_end)]
        dt = np.diff(t)
        # How regular the stream is depends on how loaded the (shared) machine is under the
        # speed-up (a late planner tick is followed by the link's re-send and then the push):
        # the benchmark reports the intervals (docs/performance-gcs.md). The test holds the
        # rate, about the nominal 20 Hz (15 allows for ticks a loaded machine skips at 8x),
        # and what PX4 needs: no gap of COM_OF_LOSS_T (1 s).
        assert dt.max() < 1.0, name
        assert len(t) >= 15.0 * (t_end - t_start - 0.5), name
        assert len(t) <= 2.0 * 20.0 * (t_end - t_start), name  # never a flood either
    assert SPEEDUP > 1  # all of the above in vehicle time, flown faster than real time

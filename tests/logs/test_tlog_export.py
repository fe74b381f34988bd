"""The .tlog writer, pymavlink read-back, and export of CSV / summary / PNG from a synthetic flight.

The flight is analytic, so every number in the export can be checked exactly: three PX4-type
vehicles fly straight lines at constant speed from their starts to their slots; the ground station
streams SET_POSITION_TARGET_LOCAL_NED at 20 Hz; vehicle 3's local frame is offset from the map
(as with several PX4 SITL instances) and must be realigned from GLOBAL_POSITION_INT.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.geo import GeoPoint, geo_to_ned, ned_to_geo
from fcdapf_mav.logs import TlogWriter, read_tlog
from fcdapf_mav.logs.cli import main as log_main
from fcdapf_mav.logs.context import PLANNING_START_TEXT, ExportContext
from fcdapf_mav.logs.csvout import CSV_COLUMNS, read_vehicle_csv
from fcdapf_mav.logs.export import export_tlog
from fcdapf_mav.logs.mavmodes import ARDUCOPTER_MODES, PX4_AUTO_SUB_MODES, PX4_MAIN_MODES, mode_name
from fcdapf_mav.logs.plot import plot_title, trajectory_figure
from fcdapf_mav.logs.tracks import extract

HOME = GeoPoint(47.397742, 8.545594, 488.0)
EPOCH = 1_700_000_000.0
STARTS = {1: (10.0, 10.0), 2: (10.0, 95.0), 3: (95.0, 25.0)}
GOALS = {1: (40.0, 50.0), 2: (40.0, 70.0), 3: (50.0, 50.0)}
OFFSETS = {1: (0.0, 0.0), 2: (0.0, 0.0), 3: (12.0, -7.0)}  # local-frame origin in the map (m)
SPEED = 5.0  # m/s
T_PLAN = 5.0  # s: planning start
T_END = 30.0  # s
ALT = 10.0  # m
NAMES = ("yellow", "blue", "green")
PX4_OFFBOARD = 6 << 16
PX4_LOITER = (4 << 16) | (3 << 24)


def _pos(sid: int, t: float) -> np.ndarray:
    """Analytic map-frame position (N, E, D) of vehicle ``sid`` at time ``t``."""
    s, g = np.array(STARTS[sid]), np.array(GOALS[sid])
    d = np.linalg.norm(g - s)
    frac = 0.0 if t < T_PLAN else min((t - T_PLAN) * SPEED / d, 1.0)
    ne = s + frac * (g - s)
    return np.array([ne[0], ne[1], -ALT])


def _vel(sid: int, t: float) -> np.ndarray:
    s, g = np.array(STARTS[sid]), np.array(GOALS[sid])
    d = np.linalg.norm(g - s)
    moving = T_PLAN <= t < T_PLAN + d / SPEED
    v = (g - s) / d * SPEED if moving else np.zeros(2)
    return np.array([v[0], v[1], 0.0])


def synth_tlog(path: Path) -> dict[str, int]:
    """Write the analytic flight to ``path``; returns how many of each message were written."""
    mav = {sid: mavlink2.MAVLink(None, sid, 1) for sid in STARTS}
    gcs = mavlink2.MAVLink(None, 255, 190)
    counts: dict[str, int] = {}
    events: list[tuple[float, int, bytes, str]] = []
    order = 0

    def put(t: float, link: mavlink2.MAVLink, msg: object) -> None:
        nonlocal order
        order += 1
        events.append((t, order, msg.pack(link), msg.get_type()))

    for step in range(int(T_END * 100) + 1):
        t = step / 100.0
        for sid in STARTS:
            m = mav[sid]
            if step % 100 == 0:  # 1 Hz heartbeat
                mode = PX4_OFFBOARD if t >= T_PLAN else PX4_LOITER
                put(t, m, m.heartbeat_encode(2, 12, 1 | 128, mode, 4))
                put(
                    t,
                    m,
                    m.battery_status_encode(
                        0, 3, 1, 2500, [16000] + [0xFFFF] * 9, 1000, 10, int(100 * t), 90
                    ),
                )
            if step % 10 == 0:  # 10 Hz position, attitude, global position
                p, v = _pos(sid, t), _vel(sid, t)
                off = OFFSETS[sid]
                local = p - np.array([off[0], off[1], 0.0])
                ms = int(t * 1000)
                put(t, m, m.local_position_ned_encode(ms, *local, *v))
                put(t, m, m.attitude_encode(ms, 0.01, -0.02, 0.5, 0, 0, 0))
                lat, lon, alt = ned_to_geo(HOME, p)
                put(
                    t,
                    m,
                    m.global_position_int_encode(
                        ms,
                        round(float(lat) * 1e7),
                        round(float(lon) * 1e7),
                        round(float(alt) * 1e3),
                        round(ALT * 1e3),
                        round(v[0] * 100),
                        round(v[1] * 100),
                        0,
                        0,
                    ),
                )
            if step % 5 == 0 and t >= 1.0:  # 20 Hz setpoint stream in the vehicle's local frame
                target = _pos(sid, t) - np.array([*OFFSETS[sid], 0.0])
                put(
                    t,
                    gcs,
                    gcs.set_position_target_local_ned_encode(
                        int(t * 1000), sid, 1, 1, 0x09F8, *target, 0, 0, 0, 0, 0, 0, 0.0, 0
                    ),
                )
        if step == int(T_PLAN * 100):
            for _ in STARTS:  # one marker per vehicle link, as the ground station sends them
                put(t, gcs, gcs.statustext_encode(6, PLANNING_START_TEXT.encode()))
    events.sort()
    with TlogWriter(path, start_epoch_s=EPOCH, flush_interval_s=0.05) as w:
        for t, _, raw, mtype in events:
            w.write(raw, t)
            counts[mtype] = counts.get(mtype, 0) + 1
    return counts


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, int]]:
    path = tmp_path_factory.mktemp("run") / "mav.tlog"
    return path, synth_tlog(path)


def _ctx() -> ExportContext:
    return ExportContext(
        names={1: "yellow", 2: "blue", 3: "green"},
        goals_ne_m=GOALS,
        tolerance_m=0.5,
        safety_distance_m=2.0,
        home=HOME,
        map_ne_m=(0.0, 100.0, 0.0, 100.0),
    )


def test_records_are_whole_and_read_back_by_pymavlink(flight: tuple[Path, dict[str, int]]):
    path, counts = flight
    data = path.read_bytes()
    # walk the records by hand: stamp, magic, length -> every record is whole
    off, n, stamps = 0, 0, []
    while off < len(data):
        (us,) = struct.unpack(">Q", data[off : off + 8])
        stamps.append(us)
        assert data[off + 8] == 0xFD
        off += 8 + 12 + data[off + 9]
        n += 1
    assert off == len(data)
    assert n == sum(counts.values())
    assert stamps[0] == round(EPOCH * 1e6)
    assert stamps[-1] == round((EPOCH + T_END) * 1e6)
    # pymavlink's own reader (what mavlogdump.py uses) sees the same messages and stamps
    conn = mavutil.mavlink_connection(str(path))
    seen: dict[str, int] = {}
    while (msg := conn.recv_match()) is not None:
        seen[msg.get_type()] = seen.get(msg.get_type(), 0) + 1
        last = msg
    conn.close()
    assert seen == counts
    assert last._timestamp == pytest.approx(EPOCH + T_END, abs=1e-6)
    recs = list(read_tlog(path))
    assert len(recs) == n
    hb = [r for r in recs if r.msg.get_type() == "HEARTBEAT" and r.msg.get_srcSystem() == 2]
    assert [r.t_unix_s - EPOCH for r in hb] == pytest.approx(list(range(int(T_END) + 1)))


def test_writer_flushes_whole_records_only(tmp_path: Path):
    link = mavlink2.MAVLink(None, 1, 1)
    raw = link.heartbeat_encode(2, 12, 1, 0, 3).pack(link)
    w = TlogWriter(tmp_path / "a.tlog", start_epoch_s=EPOCH, flush_bytes=10 * (8 + len(raw)) + 5)
    assert not (tmp_path / "a.tlog").exists()  # the constructor touches no file
    w.open()
    for k in range(95):
        w.write(raw, k * 0.1)
        size = os.path.getsize(tmp_path / "a.tlog")
        assert size % (8 + len(raw)) == 0  # never half a record on disk
    w.close()
    assert os.path.getsize(tmp_path / "a.tlog") == 95 * (8 + len(raw))
    w.write(raw, 99.0)  # after close: dropped silently
    assert os.path.getsize(tmp_path / "a.tlog") == 95 * (8 + len(raw))
    with pytest.raises(Exception, match="not a MAVLink packet"):
        TlogWriter(tmp_path / "b.tlog").open().write(b"hello world!", 0.0)


def test_truncated_tail_is_skipped(flight: tuple[Path, dict[str, int]], tmp_path: Path):
    path, counts = flight
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(path.read_bytes()[:-7])
    recs = list(read_tlog(cut))
    assert len(recs) == sum(counts.values()) - 1


def test_projection_round_trip():
    ned = np.array([[123.4, -56.7, -10.0], [0.0, 0.0, 0.0], [-900.0, 800.0, 5.0]])
    lat, lon, alt = ned_to_geo(HOME, ned)
    back = geo_to_ned(HOME, lat, lon, alt)
    np.testing.assert_allclose(back, ned, atol=1e-6)
    # 1e-5 deg of latitude is ~1.112 m
    assert geo_to_ned(HOME, HOME.lat_deg + 1e-5, HOME.lon_deg)[0] == pytest.approx(1.11195, 1e-4)


def test_mode_names():
    assert mode_name(12, 129, 6 << 16) == "OFFBOARD"
    assert mode_name(12, 129, 100925440) == "AUTO.LAND"
    assert mode_name(12, 129, 50593792) == "AUTO.LOITER"
    assert mode_name(12, 129, (4 << 16) | (42 << 24)) == "AUTO.42"
    assert mode_name(12, 129, 99 << 16) == f"Mode({99 << 16})"
    assert mode_name(3, 129, 4) == "GUIDED"
    assert mode_name(3, 129, 9) == "LAND"
    assert mode_name(3, 129, 12) == "Mode(12)"  # no ArduCopter mode 12
    # ArduPilot's numbers depend on the vehicle type: 10 is AUTO on a plane, a copter has no 12
    assert mode_name(3, 129, 10, mavlink2.MAV_TYPE_FIXED_WING) == "AUTO"
    assert mode_name(3, 129, 12, mavlink2.MAV_TYPE_FIXED_WING) == "LOITER"
    assert mode_name(0, 1, 7) == "Mode(7)"
    assert mode_name(0, 0x50, 0) == "Mode(0x50)"


def test_mode_names_agree_with_pymavlink():
    """Every mode pymavlink knows is named as pymavlink names it (PX4 AUTO sub-modes with the
    ``AUTO.`` prefix pymavlink's ``interpret_px4_mode`` leaves out)."""
    px4 = [(m, 0) for m in PX4_MAIN_MODES if m != mavutil.PX4_CUSTOM_MAIN_MODE_AUTO]
    px4 += [(mavutil.PX4_CUSTOM_MAIN_MODE_AUTO, sub) for sub in PX4_AUTO_SUB_MODES]
    assert len(px4) >= 15
    known = 0
    for main, sub in px4:
        custom = (main << 16) | (sub << 24)
        ours = mode_name(mavlink2.MAV_AUTOPILOT_PX4, 0, custom)
        theirs = mavutil.interpret_px4_mode(0, custom)
        if theirs != "UNKNOWN":  # pymavlink names READY by constant only
            prefix = "AUTO." if main == mavutil.PX4_CUSTOM_MAIN_MODE_AUTO else ""
            assert ours == prefix + theirs
            known += 1
    assert known >= 14
    for mav_type in (mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_TYPE_HEXAROTOR):
        table = mavutil.mode_mapping_bynumber(mav_type)
        assert table == ARDUCOPTER_MODES
        for number, name in table.items():
            assert mode_name(mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 129, number, mav_type) == name


def test_export_matches_the_flight(flight: tuple[Path, dict[str, int]], tmp_path: Path):
    path, counts = flight
    res = export_tlog(path, tmp_path / "out", _ctx())
    s = json.loads(res.summary_path.read_text())
    assert s == json.loads(json.dumps(res.summary))
    assert set(s["vehicles"]) == {"yellow", "blue", "green"}
    # CSV: one row per LOCAL_POSITION_NED, map-frame positions equal the analytic ones
    for sid, name in _ctx().names.items():
        cols = read_vehicle_csv(res.csv_paths[name])
        assert tuple(cols) == CSV_COLUMNS
        t = np.array(cols["t_s"], float)
        assert t.size == int(T_END * 10) + 1
        want = np.array([_pos(sid, tt) for tt in t])
        got = np.stack([np.array(cols[c], float) for c in ("north_m", "east_m", "down_m")], 1)
        np.testing.assert_allclose(got, want, atol=1e-2)  # 1e-7 deg = 1.1 cm on the wire
        sp = np.stack(
            [
                np.array([float(x) if x else np.nan for x in cols[c]])
                for c in ("sp_north_m", "sp_east_m")
            ],
            1,
        )
        ok = t >= 1.0
        np.testing.assert_allclose(sp[ok], want[ok, :2], atol=0.3)  # held up to 50 ms old
        assert np.isnan(sp[~ok]).all()
        assert set(cols["mode"][1:]) == {"AUTO.LOITER", "OFFBOARD"}
        assert set(cols["armed"]) == {"1"}
        assert float(cols["t_unix_s"][-1]) == pytest.approx(EPOCH + T_END, abs=1e-5)
        v = s["vehicles"][name]
        dist = math.dist(STARTS[sid], GOALS[sid])
        assert v["path_length_m"] == pytest.approx(dist, abs=0.05)
        assert v["final_distance_to_goal_m"] == pytest.approx(0.0, abs=0.01)
        assert v["frame_offset_ne_m"] == pytest.approx(list(OFFSETS[sid]), abs=0.01)
        assert v["energy_j"] == pytest.approx(100 * 100 * T_END)  # hJ/s * 100 J/hJ * s
        assert v["setpoints"]["count"] == counts["SET_POSITION_TARGET_LOCAL_NED"] // 3
        assert v["setpoints"]["interval"]["p50_s"] == pytest.approx(0.05, abs=1e-6)
        assert v["link"]["lost"] == 0
        assert v["link"]["heartbeats"] == int(T_END) + 1
        assert v["link"]["max_heartbeat_gap_s"] == pytest.approx(1.0, abs=1e-6)
    f = s["formation"]
    assert f["planning_start_s"] == pytest.approx(T_PLAN)
    assert f["planning_start_source"] == "STATUSTEXT"
    slowest = max(math.dist(STARTS[i], GOALS[i]) for i in STARTS) / SPEED
    # every vehicle stops on its slot and stays: first formed and settled are the same instant
    assert f["first_formed_s"] == pytest.approx(slowest, abs=0.1)
    assert f["settled_s"] == f["first_formed_s"] and f["held_fraction"] == 1.0
    # minimum separation: analytic on a fine grid
    tt = np.arange(0, T_END, 0.001)
    best = min(
        np.min([np.linalg.norm(_pos(a, x) - _pos(b, x)) for x in tt[::50]])
        for a, b in ((1, 2), (1, 3), (2, 3))
    )
    assert s["separation"]["min_m"] == pytest.approx(best, abs=0.1)
    assert s["separation"]["ok"] is True
    assert res.plot_path is not None and res.plot_path.stat().st_size > 10_000
    assert res.plot_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_export_without_mission_uses_vehicle_one_frame(flight, tmp_path: Path):
    path, _ = flight
    res = export_tlog(path, tmp_path, None, plot=False)
    s = res.summary
    assert set(s["vehicles"]) == {"sys1", "sys2", "sys3"}
    assert s["formation"]["first_formed_s"] is None and s["formation"]["settled_s"] is None
    assert "slots unknown" in s["formation"]["reason"]
    # no mission home: the map frame is vehicle 1's local frame; vehicle 3 is realigned to it
    assert s["vehicles"]["sys3"]["frame_offset_ne_m"] == pytest.approx([12.0, -7.0], abs=0.01)
    assert s["vehicles"]["sys3"]["final_pos_ned_m"][:2] == pytest.approx(GOALS[3], abs=0.01)


def test_cli_export(flight, tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    path, _ = flight
    assert log_main(["export", str(path), "--out", str(tmp_path), "--no-plot"]) == 0
    assert (tmp_path / "summary.json").is_file()
    assert (tmp_path / "vehicle_sys1.csv").is_file()
    assert "wrote 3 CSV" in capsys.readouterr().out
    assert log_main(["export", str(tmp_path / "nope.tlog")]) == 2
    assert "no such run folder or tlog" in capsys.readouterr().err
    # --mission is read by the ground station's reader, which the logs package does not import
    mission = str(Path(__file__).resolve().parents[2] / "missions" / "v_formation.yaml")
    assert log_main(["export", str(path), "--out", str(tmp_path), "--mission", mission]) == 2
    assert "needs the ground station's mission reader" in capsys.readouterr().err
    from fcdapf_mav.gcs.cli import log_main as console_log_main

    out = tmp_path / "with-mission"
    argv = ["export", str(path), "--out", str(out), "--no-plot", "--mission", mission]
    assert console_log_main(argv) == 0
    assert json.loads((out / "summary.json").read_text())["vehicles"].keys() >= {"green"}
    assert console_log_main([*argv[:-1], mission + ".missing"]) == 2
    assert "invalid mission" in capsys.readouterr().err


def test_plot_colours_follow_the_names_and_the_title_names_the_mission(flight):
    path, _ = flight
    ctx = dataclasses.replace(_ctx(), mission_name="v_formation")
    rec = extract(read_tlog(path), ctx)
    ax = trajectory_figure(rec, ctx, plot_title(ctx, path.name)).axes[0]
    tracks = {ln.get_label(): ln.get_color() for ln in ax.get_lines() if ln.get_label() in NAMES}
    assert tracks == {"yellow": "gold", "blue": "tab:blue", "green": "tab:green"}
    assert ax.get_title() == "v_formation: trajectories (o start, s end, x slot)"
    # a bare log (no mission): names are not colours -> the fixed palette; titled by the file
    bare = ExportContext()
    rec = extract(read_tlog(path), bare)
    ax = trajectory_figure(rec, bare, plot_title(bare, path.name)).axes[0]
    tracks = {ln.get_label(): ln.get_color() for ln in ax.get_lines() if ln.get_label()[0] != "_"}
    assert tracks == {"sys1": "tab:blue", "sys2": "tab:orange", "sys3": "tab:green"}
    assert ax.get_title().startswith("mav.tlog: ")

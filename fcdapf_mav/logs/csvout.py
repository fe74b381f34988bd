"""Per-vehicle CSV: one row per position sample, with the latest attitude, setpoint, mode, armed."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from fcdapf_mav.logs.tracks import VehicleTrack

CSV_COLUMNS = (
    "t_s",
    "t_unix_s",
    "north_m",
    "east_m",
    "down_m",
    "vn_m_s",
    "ve_m_s",
    "vd_m_s",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "sp_north_m",
    "sp_east_m",
    "sp_down_m",
    "sp_vn_m_s",
    "sp_ve_m_s",
    "sp_vd_m_s",
    "sp_yaw_rad",
    "mode",
    "armed",
)
"""Header of every per-vehicle CSV; positions and setpoints in the map frame (NED, m)."""


def _fmt(x: float) -> str:
    return "" if not math.isfinite(x) else f"{x:.6f}"


def write_vehicle_csv(track: VehicleTrack, path: Path, start_unix_s: float) -> Path:
    """Write ``track`` to ``path`` (CSV, header :data:`CSV_COLUMNS`); returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for k in range(track.t_s.size):
            t = float(track.t_s[k])
            row = [f"{t:.6f}", f"{start_unix_s + t:.6f}"]
            row += [_fmt(v) for v in track.pos_ned_m[k]]
            row += [_fmt(v) for v in track.vel_ned_m_s[k]]
            row += [_fmt(v) for v in track.att_rad[k]]
            row += [_fmt(v) for v in track.sp_pos_ned_m[k]]
            row += [_fmt(v) for v in track.sp_vel_ned_m_s[k]]
            row.append(_fmt(float(track.sp_yaw_rad[k])))
            row.append(track.mode[k])
            row.append("1" if track.armed[k] else "0")
            w.writerow(row)
    return path


def read_vehicle_csv(path: Path) -> dict[str, list[str]]:
    """Columns of a CSV written by :func:`write_vehicle_csv`, as strings (for tests, tools)."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {name: [r[i] for r in body] for i, name in enumerate(header)}

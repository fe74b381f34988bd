"""Run metrics from a :class:`~fcdapf_mav.logs.tracks.FlightRecord` (pure functions).

``summary.json`` holds: formation times (first formed, settled, held fraction: the one formation
detector, from the planning start, when every vehicle's slot is known), path lengths, minimum
separations (per pair and overall), energy where the vehicles report it, setpoint-stream intervals
and link statistics. Distances are in metres, times in seconds of vehicle time since the first
record of the log.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from fcdapf_mav.formation_detector import FormationCriterion, detect_mask, formed_mask
from fcdapf_mav.logs.context import ExportContext
from fcdapf_mav.logs.tracks import FlightRecord, VehicleTrack

GRID_HZ = 20.0
"""Rate (Hz) of the common time grid on which vehicles are compared."""

SUMMARY_FORMAT = "fcdapf-mav summary 2"


def path_length_m(pos_ned_m: np.ndarray, horizontal: bool = False) -> float:
    """Length (m) of the polyline through ``pos_ned_m`` (K, 3); NaN rows are skipped."""
    p = pos_ned_m[:, :2] if horizontal else pos_ned_m
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def interpolate(track: VehicleTrack, t_s: np.ndarray) -> np.ndarray:
    """Map-frame positions (len(t), 3) of ``track`` at times ``t_s``, linear; NaN outside."""
    out = np.full((t_s.size, 3), np.nan)
    if track.t_s.size == 0:
        return out
    inside = (t_s >= track.t_s[0]) & (t_s <= track.t_s[-1])
    for k in range(3):
        out[inside, k] = np.interp(t_s[inside], track.t_s, track.pos_ned_m[:, k])
    return out


def _grid(rec: FlightRecord, t_from: float = 0.0) -> np.ndarray:
    n = max(math.floor((rec.duration_s - t_from) * GRID_HZ) + 1, 1)
    return t_from + np.arange(n) / GRID_HZ


def min_separations(rec: FlightRecord) -> dict[str, Any]:
    """Minimum 3-D distance (m) for every pair of vehicles while both are airborne-or-armed.

    Returns ``{"min_m", "pair", "t_s", "pairs": {"a-b": {"min_m", "t_s"}}}``; vehicles on the
    ground and disarmed are excluded (they may legitimately stand close before takeoff).
    """
    t = _grid(rec)
    ids = sorted(rec.vehicles)
    pos = {i: interpolate(rec.vehicles[i], t) for i in ids}
    active = {}
    for i in ids:
        tr = rec.vehicles[i]
        if tr.t_s.size:
            idx = np.clip(np.searchsorted(tr.t_s, t, side="right") - 1, 0, tr.t_s.size - 1)
            active[i] = tr.armed[idx] | (-tr.pos_ned_m[idx, 2] > 0.5)
        else:
            active[i] = np.zeros(t.size, bool)
    pairs: dict[str, dict[str, float | None]] = {}
    best: tuple[float, str, float] = (math.inf, "", math.nan)
    for a, b in itertools.combinations(ids, 2):
        d = np.linalg.norm(pos[a] - pos[b], axis=1)
        d[~(active[a] & active[b])] = np.nan
        name = f"{rec.vehicles[a].name}-{rec.vehicles[b].name}"
        if np.all(np.isnan(d)):
            pairs[name] = {"min_m": None, "t_s": None}
            continue
        k = int(np.nanargmin(d))
        pairs[name] = {"min_m": float(d[k]), "t_s": float(t[k])}
        if d[k] < best[0]:
            best = (float(d[k]), name, float(t[k]))
    return {
        "min_m": None if math.isinf(best[0]) else best[0],
        "pair": best[1] or None,
        "t_s": None if math.isinf(best[0]) else best[2],
        "pairs": pairs,
    }


def formation_summary(rec: FlightRecord, ctx: ExportContext) -> dict[str, Any]:
    """The ``formation`` block: the one formation detector (``fcdapf_mav.formation_detector``) run
    over the log on a 20 Hz grid, with the mission's criterion (``ctx.tolerance_m`` horizontal,
    ``ctx.settle_speed_m_s``, ``ctx.dwell_s``).

    Times are measured from the planning start (the ground station's STATUSTEXT marker, else the
    moment the last vehicle's heartbeat first shows OFFBOARD/GUIDED, else the log start):

    * ``first_formed_s``: start of the first formed interval that held for ``dwell_s`` (what the
      ground station reports as "first formed"); ``reached_at_s`` is it in log time (seconds
      since the first record);
    * ``settled_s``: start of the final formed interval, lasting to the end of the log;
    * ``held_fraction``: fraction of the time after first formed with the formation held;
    * ``formed_at_end``: the last grid sample is formed.

    A vehicle whose log has no velocity is judged on position only. A vehicle whose position
    reports stop before the others' (lost, or left behind by the ground station) is absent from
    then on (listed in ``absent``) and the formation is judged without it. ``None`` values when a
    vehicle has no known slot or the formation is never reached (``reason`` says which).
    """
    start = rec.planning_start_s if rec.planning_start_s is not None else 0.0
    result: dict[str, Any] = {
        "first_formed_s": None,
        "settled_s": None,
        "reached_at_s": None,
        "formed_at_end": False,
        "planning_start_s": rec.planning_start_s,
        "planning_start_source": rec.planning_start_source,
        "tolerance_m": ctx.tolerance_m,
        "settle_speed_m_s": None if math.isinf(ctx.settle_speed_m_s) else ctx.settle_speed_m_s,
        "dwell_s": ctx.dwell_s,
        "held_fraction": None,
        "absent": [],
    }
    ids = sorted(rec.vehicles)
    if not ids or any(i not in ctx.goals_ne_m for i in ids):
        result["reason"] = "slots unknown (export with --mission to know them)"
        return result
    tracks = [rec.vehicles[i] for i in ids]
    last_s = np.array([tr.t_s[-1] if tr.t_s.size else -math.inf for tr in tracks])
    t = _grid(rec, start)
    t = t[t <= max(last_s.max(), start)]
    pos = np.stack([interpolate(tr, t)[:, :2] for tr in tracks], axis=1)  # (T, N, 2)
    vel = np.zeros_like(pos)
    for k, tr in enumerate(tracks):
        if tr.t_s.size and np.all(np.isfinite(tr.vel_ned_m_s[:, :2])):
            for c in range(2):
                vel[:, k, c] = np.interp(t, tr.t_s, tr.vel_ned_m_s[:, c])
    active = t[:, None] <= last_s[None, :]
    result["absent"] = [tr.name for tr, on in zip(tracks, active[-1], strict=True) if not on]
    slots = np.array([ctx.goals_ne_m[i] for i in ids], dtype=np.float64)
    criterion = FormationCriterion(ctx.tolerance_m, ctx.settle_speed_m_s, ctx.dwell_s)
    mask = formed_mask(pos, slots, criterion, vel, active)
    st = detect_mask(t, mask, criterion)
    result["formed_at_end"] = st.formed_now
    if st.settled_s is not None:
        result["settled_s"] = float(st.settled_s - start)
    if st.first_formed_s is None:
        result["reason"] = "formation not reached"
        return result
    result["reached_at_s"] = float(st.first_formed_s)
    result["first_formed_s"] = float(st.first_formed_s - start)
    result["held_fraction"] = st.held_fraction
    return result


def _percentiles(x: np.ndarray) -> dict[str, float | None]:
    if x.size == 0:
        return {"p50_s": None, "p99_s": None, "max_s": None}
    return {
        "p50_s": float(np.percentile(x, 50)),
        "p99_s": float(np.percentile(x, 99)),
        "max_s": float(x.max()),
    }


def vehicle_summary(tr: VehicleTrack, ctx: ExportContext, t_from: float | None) -> dict[str, Any]:
    """Per-vehicle block of ``summary.json``."""
    sp_dt = np.diff(tr.setpoint_t_s)
    if t_from is not None and tr.setpoint_t_s.size > 1:
        sp_dt = np.diff(tr.setpoint_t_s[tr.setpoint_t_s >= t_from])
    planning = tr.t_s >= (t_from if t_from is not None else -math.inf)
    final = tr.pos_ned_m[-1].tolist() if tr.t_s.size else None
    goal = ctx.goals_ne_m.get(tr.sysid)
    final_dist = (
        float(math.hypot(final[0] - goal[0], final[1] - goal[1])) if final and goal else None
    )
    return {
        "sysid": tr.sysid,
        "autopilot": tr.autopilot,
        "samples": int(tr.t_s.size),
        "path_length_m": path_length_m(tr.pos_ned_m),
        "path_length_planning_m": path_length_m(tr.pos_ned_m[planning], horizontal=True),
        "final_pos_ned_m": final,
        "goal_ne_m": list(goal) if goal else None,
        "final_distance_to_goal_m": final_dist,
        "frame_offset_ne_m": list(tr.frame_offset_ne_m),
        "energy_j": tr.energy_j,
        "energy_source": tr.energy_source,
        "modes": sorted(set(tr.heartbeat_modes)),
        "setpoints": {
            "count": int(tr.setpoint_t_s.size),
            "source": tr.setpoint_source,
            "interval": _percentiles(sp_dt),
        },
        "link": {
            "packets": tr.link.packets,
            "lost": tr.link.lost,
            "loss_ratio": tr.link.loss_ratio,
            "heartbeats": tr.link.heartbeats,
            "max_heartbeat_gap_s": tr.link.max_heartbeat_gap_s,
            "heartbeat_losses": tr.link.heartbeat_losses,
        },
    }


def summarize(rec: FlightRecord, ctx: ExportContext | None = None, source: str = "") -> dict:
    """The whole ``summary.json`` document (JSON-serialisable dict)."""
    ctx = ctx or ExportContext()
    formation = formation_summary(rec, ctx)
    sep = min_separations(rec)
    if ctx.safety_distance_m is not None and sep["min_m"] is not None:
        sep["safety_distance_m"] = ctx.safety_distance_m
        sep["ok"] = bool(sep["min_m"] >= ctx.safety_distance_m)
    energies = [tr.energy_j for tr in rec.vehicles.values()]
    return {
        "format": SUMMARY_FORMAT,
        "source": source,
        "start_unix_s": rec.start_unix_s,
        "duration_s": rec.duration_s,
        "formation": formation,
        "separation": sep,
        "energy_total_j": (
            float(sum(energies)) if energies and all(e is not None for e in energies) else None
        ),
        "home": None
        if rec.home is None
        else {"lat_deg": rec.home.lat_deg, "lon_deg": rec.home.lon_deg, "alt_m": rec.home.alt_m},
        "vehicles": {
            tr.name: vehicle_summary(tr, ctx, rec.planning_start_s)
            for tr in sorted(rec.vehicles.values(), key=lambda v: v.sysid)
        },
        "obstacles": {
            str(o.icao): {"callsign": o.callsign, "samples": int(o.t_s.size)}
            for o in rec.obstacles.values()
        },
        "message_counts": dict(sorted(rec.message_counts.items())),
    }

"""Turn the records of a ``.tlog`` into per-vehicle time series in the map frame (pure).

Sources, per vehicle system id (an autopilot: component 1, not a GCS):

* position/velocity: LOCAL_POSITION_NED, shifted into the map frame (see ``frames``); when a
  vehicle sends only GLOBAL_POSITION_INT, its projection around the map's geographic home;
* attitude: ATTITUDE (roll, pitch, yaw rad);
* setpoint: SET_POSITION_TARGET_LOCAL_NED the ground station sent to it (else the vehicle's
  POSITION_TARGET_LOCAL_NED echo), in the vehicle's local frame, shifted like positions;
* mode / armed: HEARTBEAT;
* energy: BATTERY_STATUS ``energy_consumed`` (hJ), else ``current_consumed`` (mAh) x voltage;
* link: sequence-number gaps, heartbeat gaps.

Moving obstacles seen as ADSB_VEHICLE traffic become obstacle tracks.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fcdapf_mav.geo import GeoPoint, geo_to_ned, ned_to_geo
from fcdapf_mav.logs.context import PLANNING_END_TEXT, PLANNING_START_TEXT, ExportContext
from fcdapf_mav.logs.frames import estimate_local_origin
from fcdapf_mav.logs.mavmodes import (
    MAV_COMP_ID_AUTOPILOT1,
    OFFBOARD_LIKE,
    is_armed,
    is_vehicle_heartbeat,
    mode_name,
)
from fcdapf_mav.logs.tlog import TlogRecord

FRAME_ALIGN_SNAP_M = 0.5
"""Local-frame offsets smaller than this (m) are taken as zero: the frames already coincide."""

# type_mask bits of SET_POSITION_TARGET_LOCAL_NED (MAVLink POSITION_TARGET_TYPEMASK)
_IGNORE_POS = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_IGNORE_VEL = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
_IGNORE_YAW = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE


@dataclass
class LinkStats:
    """Link quality of one vehicle as seen in the log."""

    packets: int = 0
    lost: int = 0
    heartbeats: int = 0
    max_heartbeat_gap_s: float = 0.0
    heartbeat_losses: int = 0
    """Gaps between heartbeats longer than 3 s (MAVSDK's connection-lost threshold)."""

    @property
    def loss_ratio(self) -> float:
        """Fraction of packets lost, from sequence-number gaps."""
        total = self.packets + self.lost
        return self.lost / total if total else 0.0


@dataclass
class VehicleTrack:
    """Time series of one vehicle; ``t_s`` is seconds since the first record of the log.

    Row ``k`` of every ``(K, ...)`` array belongs to position sample ``k``; attitude, setpoint,
    mode and armed are the latest values known at ``t_s[k]`` (NaN / "" before the first).
    """

    sysid: int
    name: str
    autopilot: int = 0
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pos_ned_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    vel_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    att_rad: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sp_pos_ned_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sp_vel_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sp_yaw_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mode: list[str] = field(default_factory=list)
    armed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    heartbeat_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    heartbeat_modes: list[str] = field(default_factory=list)
    setpoint_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    setpoint_source: str = "none"
    energy_j: float | None = None
    energy_source: str = "unknown"
    frame_offset_ne_m: tuple[float, float] = (0.0, 0.0)
    link: LinkStats = field(default_factory=LinkStats)


@dataclass
class ObstacleTrack:
    """A moving obstacle (ADSB_VEHICLE): times (s) and map-frame NED positions (m)."""

    icao: int
    callsign: str
    t_s: np.ndarray
    pos_ned_m: np.ndarray


@dataclass
class FlightRecord:
    """Everything extracted from one log."""

    start_unix_s: float
    duration_s: float
    vehicles: dict[int, VehicleTrack]
    obstacles: dict[int, ObstacleTrack]
    planning_start_s: float | None
    planning_end_s: float | None
    planning_start_source: str
    home: GeoPoint | None
    message_counts: dict[str, int]


def _setpoint_fields(msg: object) -> tuple[np.ndarray, np.ndarray, float]:
    mask = int(msg.type_mask)
    nan3 = np.full(3, np.nan)
    pos = nan3 if mask & _IGNORE_POS == _IGNORE_POS else np.array([msg.x, msg.y, msg.z], float)
    vel = nan3 if mask & _IGNORE_VEL == _IGNORE_VEL else np.array([msg.vx, msg.vy, msg.vz], float)
    yaw = math.nan if mask & _IGNORE_YAW else float(msg.yaw)
    return pos, vel, yaw


_NOT_PROVIDED = -1
"""BATTERY_STATUS ``energy_consumed`` / ``current_consumed`` when the battery does not know it."""
_NO_CELL_MV = 0xFFFF
"""BATTERY_STATUS ``voltages[i]`` of a cell that does not exist (UINT16_MAX)."""


def _battery_energy_j(msg: object) -> float | None:
    if getattr(msg, "energy_consumed", _NOT_PROVIDED) not in (_NOT_PROVIDED, None):
        return float(msg.energy_consumed) * 100.0  # hJ -> J
    if getattr(msg, "current_consumed", _NOT_PROVIDED) in (_NOT_PROVIDED, None):
        return None
    cells = [v for v in msg.voltages if v != _NO_CELL_MV]
    if not cells:
        return None
    volts = sum(cells) / 1000.0
    return float(msg.current_consumed) * 3.6 * volts  # mAh * 3.6 C/mAh * V = J


def _hold_index(t_samples: np.ndarray, t_events: np.ndarray) -> np.ndarray:
    """Index of the latest event at or before each sample (-1 if none)."""
    return np.searchsorted(t_events, t_samples, side="right") - 1


def _held(values: np.ndarray, idx: np.ndarray, fill: float = np.nan) -> np.ndarray:
    out_shape = (idx.size, *values.shape[1:])
    out = np.full(out_shape, fill, dtype=np.float64)
    ok = idx >= 0
    if values.shape[0]:
        out[ok] = values[idx[ok]]
    return out


def extract(records: Iterable[TlogRecord], ctx: ExportContext | None = None) -> FlightRecord:
    """Build a :class:`FlightRecord` from decoded records (any source, file order)."""
    ctx = ctx or ExportContext()
    t0: float | None = None
    t_last = 0.0
    counts: dict[str, int] = defaultdict(int)
    hb: dict[int, list[tuple[float, str, bool, int]]] = defaultdict(list)
    local: dict[int, list[tuple[float, float, float, float, float, float, float]]] = defaultdict(
        list
    )
    glob: dict[int, list[tuple[float, float, float, float, float]]] = defaultdict(list)
    att: dict[int, list[tuple[float, float, float, float]]] = defaultdict(list)
    sp_gcs: dict[int, list[tuple[float, np.ndarray, np.ndarray, float]]] = defaultdict(list)
    sp_echo: dict[int, list[tuple[float, np.ndarray, np.ndarray, float]]] = defaultdict(list)
    energy: dict[int, list[tuple[float, float]]] = defaultdict(list)
    seq_last: dict[tuple[int, int], int] = {}
    stats: dict[int, LinkStats] = defaultdict(LinkStats)
    homes: dict[int, GeoPoint] = {}
    adsb: dict[int, list[tuple[float, float, float, float]]] = defaultdict(list)
    callsigns: dict[int, str] = {}
    start_marks: list[float] = []
    end_marks: list[float] = []

    for rec in records:
        msg = rec.msg
        if t0 is None:
            t0 = rec.t_unix_s
        # stamps are whole µs; the float difference of two ~1.8e9 s values is within 0.25 µs
        t = round((rec.t_unix_s - t0) * 1e6) / 1e6
        t_last = max(t_last, t)
        mtype = msg.get_type()
        counts[mtype] += 1
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        key = (src, comp)
        seq = msg.get_seq()
        if key in seq_last:
            gap = (seq - seq_last[key] - 1) % 256
            # a large "gap" is a reboot or a reordered duplicate, not 200+ lost packets
            if gap < 128:
                stats[src].lost += gap
        seq_last[key] = seq
        stats[src].packets += 1

        if mtype == "HEARTBEAT":
            if is_vehicle_heartbeat(msg.type, msg.autopilot, comp):
                hb[src].append(
                    (
                        t,
                        mode_name(msg.autopilot, msg.base_mode, msg.custom_mode, msg.type),
                        is_armed(msg.base_mode),
                        msg.autopilot,
                    )
                )
        elif mtype == "LOCAL_POSITION_NED":
            local[src].append((t, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
        elif mtype == "GLOBAL_POSITION_INT":
            glob[src].append(
                (
                    t,
                    msg.lat * 1e-7,
                    msg.lon * 1e-7,
                    msg.alt * 1e-3,
                    math.hypot(msg.vx, msg.vy) * 1e-2,
                )
            )
        elif mtype == "ATTITUDE":
            att[src].append((t, msg.roll, msg.pitch, msg.yaw))
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            sp_gcs[msg.target_system].append((t, *_setpoint_fields(msg)))
        elif mtype == "POSITION_TARGET_LOCAL_NED":
            sp_echo[src].append((t, *_setpoint_fields(msg)))
        elif mtype == "BATTERY_STATUS":
            e = _battery_energy_j(msg)
            if e is not None:
                energy[src].append((t, e))
        elif mtype == "HOME_POSITION" and comp == MAV_COMP_ID_AUTOPILOT1:
            homes.setdefault(
                src, GeoPoint(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
            )
        elif mtype == "ADSB_VEHICLE":
            adsb[msg.ICAO_address].append((t, msg.lat * 1e-7, msg.lon * 1e-7, msg.altitude * 1e-3))
            callsigns[msg.ICAO_address] = str(msg.callsign).rstrip("\x00 ")
        elif mtype == "STATUSTEXT":
            text = str(msg.text).rstrip("\x00")
            if text.startswith(PLANNING_START_TEXT):
                start_marks.append(t)
            elif text.startswith(PLANNING_END_TEXT):
                end_marks.append(t)

    if t0 is None:
        raise ValueError("the log holds no MAVLink message")

    vehicle_ids = sorted(hb)
    # geographic reference of the map frame: the mission's home, else vehicle 1's local origin
    ref = ctx.home
    provisional = ref
    if provisional is None:
        for sid in vehicle_ids:
            if glob[sid]:
                g = glob[sid][0]
                provisional = GeoPoint(g[1], g[2], g[3])
                break
    origins: dict[int, np.ndarray] = {}
    if provisional is not None:
        for sid in vehicle_ids:
            if glob[sid] and local[sid]:
                origins[sid] = _local_origin(provisional, np.array(glob[sid]), np.array(local[sid]))
    if ctx.home is not None:
        ref_offset = np.zeros(2)
    elif origins:
        ref_offset = origins[min(origins)]
    else:
        ref_offset = np.zeros(2)
    if ref is None and provisional is not None:
        # the map origin is vehicle 1's local origin: express it geographically for ADSB
        lat, lon, _ = ned_to_geo(provisional, np.array([ref_offset[0], ref_offset[1], 0.0]))
        ref = GeoPoint(float(lat), float(lon), provisional.alt_m)

    vehicles: dict[int, VehicleTrack] = {}
    for sid in vehicle_ids:
        offset = origins.get(sid, ref_offset) - ref_offset
        if np.all(np.abs(offset) < FRAME_ALIGN_SNAP_M):
            offset = np.zeros(2)
        shift = np.array([offset[0], offset[1], 0.0])
        tr = VehicleTrack(sysid=sid, name=ctx.name_of(sid), autopilot=hb[sid][-1][3])
        tr.frame_offset_ne_m = (float(offset[0]), float(offset[1]))
        if local[sid]:
            arr = np.array(local[sid], dtype=np.float64)
            tr.t_s = arr[:, 0]
            tr.pos_ned_m = arr[:, 1:4] + shift
            tr.vel_ned_m_s = arr[:, 4:7]
        elif glob[sid] and ref is not None:
            arr = np.array(glob[sid], dtype=np.float64)
            tr.t_s = arr[:, 0]
            tr.pos_ned_m = geo_to_ned(ref, arr[:, 1], arr[:, 2], arr[:, 3])
            tr.vel_ned_m_s = np.full((arr.shape[0], 3), np.nan)
        n = tr.t_s.size
        if att[sid]:
            a = np.array(att[sid], dtype=np.float64)
            tr.att_rad = _held(a[:, 1:4], _hold_index(tr.t_s, a[:, 0]))
        else:
            tr.att_rad = np.full((n, 3), np.nan)
        sps, tr.setpoint_source = (
            (sp_gcs[sid], "gcs")
            if sp_gcs.get(sid)
            else ((sp_echo[sid], "vehicle") if sp_echo.get(sid) else ([], "none"))
        )
        if sps:
            st = np.array([s[0] for s in sps])
            idx = _hold_index(tr.t_s, st)
            tr.sp_pos_ned_m = _held(np.array([s[1] for s in sps]), idx) + shift
            tr.sp_vel_ned_m_s = _held(np.array([s[2] for s in sps]), idx)
            tr.sp_yaw_rad = _held(np.array([s[3] for s in sps]), idx)
            tr.setpoint_t_s = st
        else:
            tr.sp_pos_ned_m = np.full((n, 3), np.nan)
            tr.sp_vel_ned_m_s = np.full((n, 3), np.nan)
            tr.sp_yaw_rad = np.full(n, np.nan)
        ht = np.array([h[0] for h in hb[sid]])
        hidx = _hold_index(tr.t_s, ht)
        tr.mode = [hb[sid][i][1] if i >= 0 else "" for i in hidx]
        tr.armed = np.array([hb[sid][i][2] if i >= 0 else False for i in hidx], dtype=bool)
        tr.heartbeat_t_s = ht
        tr.heartbeat_modes = [h[1] for h in hb[sid]]
        if energy[sid]:
            tr.energy_j = energy[sid][-1][1] - energy[sid][0][1]
            tr.energy_source = "BATTERY_STATUS"
        link = stats[sid]
        link.heartbeats = ht.size
        if ht.size > 1:
            gaps = np.diff(ht)
            link.max_heartbeat_gap_s = float(gaps.max())
            link.heartbeat_losses = int((gaps > 3.0).sum())
        tr.link = link
        vehicles[sid] = tr

    obstacles: dict[int, ObstacleTrack] = {}
    if ref is not None:
        for icao, rows in adsb.items():
            a = np.array(rows, dtype=np.float64)
            obstacles[icao] = ObstacleTrack(
                icao, callsigns.get(icao, ""), a[:, 0], geo_to_ned(ref, a[:, 1], a[:, 2], a[:, 3])
            )

    planning_start, source = (start_marks[0], "STATUSTEXT") if start_marks else (None, "none")
    if planning_start is None and vehicles:
        firsts = []
        for tr in vehicles.values():
            hits = [
                t
                for t, m in zip(tr.heartbeat_t_s, tr.heartbeat_modes, strict=True)
                if m in OFFBOARD_LIKE
            ]
            if hits:
                firsts.append(hits[0])
        if len(firsts) == len(vehicles):
            planning_start, source = max(firsts), "heartbeat"
    planning_end = end_marks[-1] if end_marks else None

    return FlightRecord(
        start_unix_s=t0,
        duration_s=t_last,
        vehicles=vehicles,
        obstacles=obstacles,
        planning_start_s=planning_start,
        planning_end_s=planning_end,
        planning_start_source=source,
        home=ref,
        message_counts=dict(counts),
    )


def _local_origin(ref: GeoPoint, glob: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Map-frame (N, E) of a vehicle's local origin from nearest (global, local) sample pairs."""
    idx = np.clip(np.searchsorted(local[:, 0], glob[:, 0]), 0, local.shape[0] - 1)
    prev = np.clip(idx - 1, 0, local.shape[0] - 1)
    closer = np.abs(local[prev, 0] - glob[:, 0]) < np.abs(local[idx, 0] - glob[:, 0])
    idx = np.where(closer, prev, idx)
    near = np.abs(local[idx, 0] - glob[:, 0]) < 0.1
    if not near.any():
        near = np.ones_like(near)
    return estimate_local_origin(
        ref, glob[near, 1], glob[near, 2], local[idx[near], 1:3], glob[near, 4]
    )

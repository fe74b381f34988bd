"""Compiled kinematic telemetry: every link's high-rate streams scheduled, encoded and framed in
one call per scheduler tick.

The streams that read only a vehicle's clock and motion (``StreamDef.status`` False:
:data:`KIN_STREAMS`; the GPS fix and the throttle follow from them) are most of what a PX4-like
vehicle sends: at PX4's onboard rates 271 of its about 290 frames per vehicle-second. Encoded one
frame at a time in Python they cost about 5 us each and were the emulator's largest cost at full
speed; here they cost well under one. What stays in Python reads modes, health, battery or the
setpoint: HEARTBEAT, SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE, HOME_POSITION,
POSITION_TARGET_LOCAL_NED.

What is defined here, once:

- :func:`kinematics`: a vehicle's state row and clock -> its kinematic vector (``KV_*``, the
  fields of ``telemetry.KINEMATIC_FIELDS`` in ``telemetry.KV_FIELDS`` order). The kernel
  computes it for every vehicle per tick; ``snapshot.fill_kinematics`` copies the same vector
  into the ``Snapshot`` that the status streams read.
- :func:`stream_values`: the field values of each kinematic message. ``telemetry.STREAMS``'
  encoders of these messages call it (REQUEST_MESSAGE, the codec cross-check tests).
- the framing of those frames (MAVLink 2 header, trailing-zero truncation, CRC-16/MCRF4XX with
  the message's CRC_EXTRA), byte for byte what ``codec.frame_v2`` makes of the same payload
  (``tests/emulator/test_wire_kernel.py``). Signing stays in Python: the kernel sets the signed
  flag and the CRC over it, :class:`KinematicWire` appends each frame's signature block.

The wire layouts (field order, types, array lengths, CRC_EXTRA) come from pymavlink's message
definitions at import (:func:`layout_table`), as ``codec.PayloadPacker``'s do, and are passed to
the kernel as arrays, so that a cached kernel never holds a stale layout. The unit helpers and
the geodetic conversion are compiled from their Python source (``units``, ``geo``); numba's disk
cache watches only this file, so :data:`DEPS_STAMP` (a hash of those sources, compiled in)
tells a stale cache, as ``control.kernel`` does.
"""

from __future__ import annotations

import hashlib
import math
import operator
import re
import struct
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from fcdapf_mav import geo as _geo
from fcdapf_mav import state as _state
from fcdapf_mav.emulator import units as _units
from fcdapf_mav.emulator.codec import MSG_CLASSES, mavlink
from fcdapf_mav.state import PHI, PSI, THETA, VN, X

if TYPE_CHECKING:
    from fcdapf_mav.emulator.codec import SigningState
    from fcdapf_mav.emulator.link import Link

KIN_STREAMS: tuple[str, ...] = (
    "SYSTEM_TIME",
    "GPS_RAW_INT",
    "ATTITUDE",
    "ATTITUDE_QUATERNION",
    "LOCAL_POSITION_NED",
    "GLOBAL_POSITION_INT",
    "VFR_HUD",
    "ALTITUDE",
    "EKF_STATUS_REPORT",
    "TIMESYNC",
)
"""The kinematic streams, in ``telemetry.STREAMS`` order (also their order on the wire in a
tick)."""
S_SYSTEM_TIME, S_GPS, S_ATTITUDE, S_ATT_Q, S_LOCAL_POS, S_GLOBAL_POS = range(6)
S_VFR_HUD, S_ALTITUDE, S_EKF, S_TIMESYNC = range(6, 10)
N_KIN = len(KIN_STREAMS)

# kinematic vector of a vehicle (float64; the integers are exact)
KV_T, KV_BOOT_MS, KV_USEC, KV_UNIX_USEC = 0, 1, 2, 3
KV_N, KV_E, KV_D, KV_VN, KV_VE, KV_VD = 4, 5, 6, 7, 8, 9
KV_ROLL, KV_PITCH, KV_YAW, KV_P, KV_Q, KV_R = 10, 11, 12, 13, 14, 15
KV_LAT_E7, KV_LON_E7, KV_ALT, KV_HOME_ALT, KV_LOCAL_VALID = 16, 17, 18, 19, 20
KV_GPS_FIX, KV_SATELLITES, KV_THROTTLE = 21, 22, 23
NKV = 24

EKF_READY_FLAGS = 0x37F
"""ArduPilot EKF_STATUS_FLAGS once converged: attitude, velocity (horizontal, vertical), position
(horizontal relative / absolute, vertical absolute / AGL), predicted horizontal positions."""
EKF_UNINITIALIZED = 0x400

# per-vehicle constants
VP_LAT0, VP_LON0, VP_ALT0, VP_START_UNIX, VP_HOME_ALT, VP_BOOT_S, VP_LOCAL_EARLY = range(7)
VP_OMEGA_MAX_SQ = 7
NVP = 8

# per-link table
LT_VEHICLE, LT_SYSID, LT_COMPID, LT_SIGNED = range(4)

# wire item types
T_F32, T_F64, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64 = range(10)
_TYPE_OF = {"f": T_F32, "d": T_F64, "b": T_I8, "B": T_U8, "h": T_I16, "H": T_U16}
_TYPE_OF |= {"i": T_I32, "I": T_U32, "q": T_I64, "Q": T_U64}
_SIZE = np.array([4, 8, 1, 1, 2, 2, 4, 4, 8, 8], dtype=np.int64)
_IS_FLOAT = (T_F32, T_F64)

HEADER_LEN = 10
FRAME_OVERHEAD = HEADER_LEN + 2


def _deps_stamp() -> int:
    h = hashlib.sha256()
    for module in (_geo, _units, _state):
        h.update(Path(module.__file__).read_bytes())  # type: ignore[arg-type]
    return int.from_bytes(h.digest()[:6], "little")


DEPS_STAMP = _deps_stamp()

_ned_to_geodetic = njit(inline="always")(_geo.ned_to_geodetic_deg)
_quaternion = njit(inline="always")(_units.quaternion_from_euler)
_cdeg = njit(inline="always")(_units.cdeg_heading)
_clamp16 = njit(inline="always")(_units.clamp16)


# --- layouts -------------------------------------------------------------------------------------
def _struct_items(fmt: str) -> list[tuple[str, int]]:
    """(type char, count) of each wire slot of a pymavlink ``unpacker`` format such as
    ``"<Ifffffff4f"``."""
    struct.Struct(fmt)  # a format struct cannot read raises here
    return [(char, int(count or 1)) for count, char in re.findall(r"(\d*)([a-zA-Z])", fmt)]


class Layout:
    """One kinematic message's wire layout (from pymavlink's definition)."""

    def __init__(self, name: str) -> None:
        cls = MSG_CLASSES[getattr(mavlink, f"MAVLINK_MSG_ID_{name}")]
        self.name = name
        self.msgid: int = cls.id
        self.crc_extra: int = cls.crc_extra
        self.payload_len: int = cls.unpacker.size
        slots = _struct_items(cls.unpacker.format.lstrip("<"))
        if len(slots) != len(cls.fieldnames):
            raise RuntimeError(f"{name}: cannot read the wire layout {cls.unpacker.format!r}")
        decl_of_slot = [0] * len(slots)
        for decl, slot in enumerate(cls.orders):
            decl_of_slot[slot] = decl
        types_by_decl = [0] * len(slots)
        counts_by_decl = [0] * len(slots)
        for slot, (char, count) in enumerate(slots):
            if char not in _TYPE_OF:
                raise RuntimeError(f"{name}: field type {char!r} is not compiled")
            types_by_decl[decl_of_slot[slot]] = _TYPE_OF[char]
            counts_by_decl[decl_of_slot[slot]] = count
        self.decl: list[tuple[int, int, bool, bool]] = []
        """Per declared field: (first flat value index, count, is an array, is a float)."""
        start = 0
        for t, count in zip(types_by_decl, counts_by_decl, strict=True):
            self.decl.append((start, count, count > 1, t in _IS_FLOAT))
            start += count
        self.n_values = start
        self.items: list[tuple[int, int, int]] = []
        """(flat value index, type, payload offset) of each wire item, in wire order."""
        off = 0
        for slot, (char, count) in enumerate(slots):
            first = self.decl[decl_of_slot[slot]][0]
            for j in range(count):
                self.items.append((first + j, _TYPE_OF[char], off))
                off += int(_SIZE[_TYPE_OF[char]])
        if off != self.payload_len:
            raise RuntimeError(f"{name}: layout covers {off} of {self.payload_len} bytes")


def layout_table() -> tuple[list[Layout], np.ndarray, np.ndarray]:
    """The layouts of :data:`KIN_STREAMS` and their kernel arrays: ``head[k]`` = (msgid,
    crc_extra, payload length, number of items), ``items[k, j]`` = (value index, type, offset)."""
    layouts = [Layout(name) for name in KIN_STREAMS]
    max_items = max(len(lay.items) for lay in layouts)
    head = np.zeros((N_KIN, 4), dtype=np.int64)
    items = np.zeros((N_KIN, max_items, 3), dtype=np.int64)
    for k, lay in enumerate(layouts):
        head[k] = (lay.msgid, lay.crc_extra, lay.payload_len, len(lay.items))
        items[k, : len(lay.items)] = lay.items
    return layouts, head, items


LAYOUTS, LAYOUT_HEAD, LAYOUT_ITEMS = layout_table()
MAX_VALUES = max(lay.n_values for lay in LAYOUTS)
MAX_FRAME = FRAME_OVERHEAD + max(lay.payload_len for lay in LAYOUTS)
LINK_CAPACITY = N_KIN * MAX_FRAME
"""Bytes of one link's kinematic frames of one tick, at most."""


# --- compiled ------------------------------------------------------------------------------------
@njit(cache=True)
def kinematics(
    state: np.ndarray, omega: np.ndarray, i: int, t: float, vp: np.ndarray, kin: np.ndarray
) -> None:
    """Vehicle ``i``'s kinematic vector at vehicle time ``t`` into ``kin[i]``. A non-finite state
    (its physics failed) leaves the motion fields as they were: the vehicle keeps reporting the
    last state it had, at the current time. (A finite state large enough to overflow the sum is
    far outside any map, and held too.)

    Besides motion and clock it holds two quantities that follow from them: the GPS fix (a
    perfect 3D fix with 12 satellites once the boot time has passed, no fix with 3 before) and
    the throttle (per cent of the largest sum of squared rotor speeds)."""
    k = kin[i]
    c = vp[i]
    k[KV_T] = t
    k[KV_BOOT_MS] = int(t * 1000.0) & 0xFFFFFFFF
    k[KV_USEC] = int(t * 1e6)
    k[KV_UNIX_USEC] = int((c[VP_START_UNIX] + t) * 1e6)
    k[KV_HOME_ALT] = c[VP_HOME_ALT]
    ready = t >= c[VP_BOOT_S]
    k[KV_LOCAL_VALID] = 1.0 if (ready or c[VP_LOCAL_EARLY] != 0.0) else 0.0
    k[KV_GPS_FIX] = 3.0 if ready else 1.0
    k[KV_SATELLITES] = 12.0 if ready else 3.0
    w = omega[i]
    w2 = 0.0
    for j in range(w.shape[0]):
        w2 += w[j] * w[j]
    if math.isfinite(w2):
        k[KV_THROTTLE] = min(100, int(100.0 * w2 / c[VP_OMEGA_MAX_SQ]))
    row = state[i]
    total = 0.0
    for j in range(row.shape[0]):
        total += row[j]
    if not math.isfinite(total):
        return
    k[KV_N], k[KV_E], k[KV_D] = row[X], row[X + 1], row[X + 2]
    k[KV_VN], k[KV_VE], k[KV_VD] = row[VN], row[VN + 1], row[VN + 2]
    k[KV_ROLL], k[KV_PITCH], k[KV_YAW] = row[PHI], row[THETA], row[PSI]
    k[KV_P], k[KV_Q], k[KV_R] = row[9], row[10], row[11]
    lat, lon, alt = _ned_to_geodetic(
        row[X], row[X + 1], row[X + 2], c[VP_LAT0], c[VP_LON0], c[VP_ALT0]
    )
    k[KV_LAT_E7] = round(lat * 1e7)
    k[KV_LON_E7] = round(lon * 1e7)
    k[KV_ALT] = alt


@njit(cache=True)
def stream_values(s: int, k: np.ndarray, vf: np.ndarray, vi: np.ndarray) -> bool:
    """Field values of kinematic stream ``s`` from kinematic vector ``k``, at their flat
    declaration index: integers into ``vi``, floats into ``vf``. False: nothing to send
    (LOCAL_POSITION_NED before the vehicle has a local origin)."""
    boot = np.int64(k[KV_BOOT_MS])
    if s == S_SYSTEM_TIME:  # Unix time of the vehicle clock, time since boot
        vi[0] = np.int64(k[KV_UNIX_USEC])
        vi[1] = boot
    elif s == S_GPS:  # a perfect fix at the true position (once booted)
        speed = math.hypot(k[KV_VN], k[KV_VE])
        alt_mm = int(k[KV_ALT] * 1000.0)
        vi[0] = np.int64(k[KV_USEC])
        vi[1] = np.int64(k[KV_GPS_FIX])
        vi[2] = np.int64(k[KV_LAT_E7])
        vi[3] = np.int64(k[KV_LON_E7])
        vi[4] = alt_mm
        vi[5], vi[6] = 80, 120  # eph, epv (cm)
        vi[7] = int(speed * 100.0)
        cog = round(math.degrees(math.atan2(k[KV_VE], k[KV_VN])) * 100.0) % 36000
        vi[8] = cog if speed > 0.2 else 65535  # course over ground unknown at a standstill
        vi[9] = np.int64(k[KV_SATELLITES])
        vi[10] = alt_mm  # alt_ellipsoid: the model's geoid is the ellipsoid
        vi[11], vi[12], vi[13], vi[14], vi[15] = 300, 500, 100, 0, 0  # accuracies (mm, mm/s)
    elif s == S_VFR_HUD:  # no wind: airspeed = groundspeed
        speed = math.hypot(k[KV_VN], k[KV_VE])
        vf[0], vf[1] = speed, speed
        vi[2] = round(math.degrees(k[KV_YAW])) % 360
        vi[3] = np.int64(k[KV_THROTTLE])
        vf[4], vf[5] = k[KV_ALT], -k[KV_VD]
    elif s == S_ATTITUDE:  # Euler angles (rad), body rates (rad/s)
        vi[0] = boot
        for j in range(6):
            vf[1 + j] = k[KV_ROLL + j]
    elif s == S_ATT_Q:  # q1 = w; no representation offset
        vi[0] = boot
        w, x, y, z = _quaternion(k[KV_ROLL], k[KV_PITCH], k[KV_YAW])
        vf[1], vf[2], vf[3], vf[4] = w, x, y, z
        vf[5], vf[6], vf[7] = k[KV_P], k[KV_Q], k[KV_R]
        for j in range(4):
            vf[8 + j] = 0.0
    elif s == S_LOCAL_POS:  # relative to this vehicle's EKF origin
        if k[KV_LOCAL_VALID] == 0.0:
            return False
        vi[0] = boot
        for j in range(6):
            vf[1 + j] = k[KV_N + j]
    elif s == S_GLOBAL_POS:  # 1e7 deg, mm AMSL, mm above home, cm/s, cdeg
        alt = k[KV_ALT]
        vi[0] = boot
        vi[1] = np.int64(k[KV_LAT_E7])
        vi[2] = np.int64(k[KV_LON_E7])
        vi[3] = int(alt * 1000.0)
        vi[4] = int((alt - k[KV_HOME_ALT]) * 1000.0)
        vi[5] = _clamp16(k[KV_VN] * 100.0)
        vi[6] = _clamp16(k[KV_VE] * 100.0)
        vi[7] = _clamp16(k[KV_VD] * 100.0)
        vi[8] = _cdeg(k[KV_YAW])
    elif s == S_ALTITUDE:  # flat ground at home altitude: terrain clearance = relative altitude
        alt = k[KV_ALT]
        rel = alt - k[KV_HOME_ALT]
        vi[0] = np.int64(k[KV_USEC])
        vf[1], vf[2], vf[3], vf[4] = alt, alt, -k[KV_D], rel
        vf[5] = math.nan
        vf[6] = max(rel, 0.0)
    elif s == S_EKF:  # ArduPilot: converged once booted; variances small and constant
        vi[0] = EKF_READY_FLAGS if k[KV_GPS_FIX] >= 3.0 else EKF_UNINITIALIZED
        vf[1], vf[2], vf[3], vf[4], vf[5], vf[6] = 0.02, 0.02, 0.02, 0.01, 0.0, 0.0
    elif s == S_TIMESYNC:  # a request: tc1 = 0, ts1 = vehicle time (ns); clients answer it
        vi[0] = 0
        vi[1] = np.int64(k[KV_USEC]) * 1000
    else:
        return False
    return True


@njit(cache=True)
def compiled_stamp() -> int:
    """:data:`DEPS_STAMP` as the cached code was compiled with (see :meth:`KinematicWire.compile`:
    numba's disk cache watches only this file, not the sources it inlines)."""
    return DEPS_STAMP


@njit(inline="always")
def _crc(b: int, crc: int) -> int:
    tmp = (b ^ crc) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@njit(cache=True)
def write_frame(
    buf: np.ndarray,
    pos: int,
    s: int,
    head: np.ndarray,
    items: np.ndarray,
    vf: np.ndarray,
    vi: np.ndarray,
    seq: int,
    sysid: int,
    compid: int,
    signed: bool,
) -> int:
    """Frame stream ``s``'s values into ``buf`` at ``pos`` (MAVLink 2, trailing zeros cut, the
    signed flag set if ``signed``; no signature block); returns the frame's length."""
    p0 = pos + HEADER_LEN
    f32 = np.empty(1, dtype=np.float32)
    f32b = f32.view(np.uint8)
    f64 = np.empty(1, dtype=np.float64)
    f64b = f64.view(np.uint8)
    for j in range(head[s, 3]):
        src, typ, off = items[s, j, 0], items[s, j, 1], items[s, j, 2]
        a = p0 + off
        if typ == T_F32:
            f32[0] = vf[src]
            for b in range(4):
                buf[a + b] = f32b[b]
        elif typ == T_F64:
            f64[0] = vf[src]
            for b in range(8):
                buf[a + b] = f64b[b]
        else:
            x = vi[src]
            for b in range(_SIZE[typ]):
                buf[a + b] = (x >> (8 * b)) & 0xFF
    n = head[s, 2]
    while n > 1 and buf[p0 + n - 1] == 0:
        n -= 1
    msgid = head[s, 0]
    buf[pos] = 0xFD
    buf[pos + 1] = n
    buf[pos + 2] = 1 if signed else 0
    buf[pos + 3] = 0
    buf[pos + 4] = seq
    buf[pos + 5] = sysid
    buf[pos + 6] = compid
    buf[pos + 7] = msgid & 0xFF
    buf[pos + 8] = (msgid >> 8) & 0xFF
    buf[pos + 9] = (msgid >> 16) & 0xFF
    crc = 0xFFFF
    for j in range(pos + 1, p0 + n):
        crc = _crc(buf[j], crc)
    crc = _crc(head[s, 1], crc)
    buf[p0 + n] = crc & 0xFF
    buf[p0 + n + 1] = crc >> 8
    return FRAME_OVERHEAD + n


@njit(cache=True)
def tick_kernel(
    t: float,
    state: np.ndarray,
    omega: np.ndarray,
    kin: np.ndarray,
    vp: np.ndarray,
    links: np.ndarray,
    seq: np.ndarray,
    interval: np.ndarray,
    next_due: np.ndarray,
    head: np.ndarray,
    items: np.ndarray,
    out: np.ndarray,
    ends: np.ndarray,
    sent: np.ndarray,
) -> int:
    """Every vehicle's kinematics at ``t``, then each link's kinematic streams that are due, framed
    into ``out[link]``: ``ends[link, 0]`` frames, the j-th ending at ``ends[link, j]``. A stream's
    schedule advances as ``telemetry.StreamTable.due``'s does. Returns the number of links that
    sent, each listed in ``sent`` as (link, frames, bytes)."""
    for i in range(state.shape[0]):
        kinematics(state, omega, i, t, vp, kin)
    vf = np.zeros(items.shape[1])
    vi = np.zeros(items.shape[1], dtype=np.int64)
    reached = t + 1e-9
    total = 0
    for lk in range(links.shape[0]):
        v = links[lk, LT_VEHICLE]
        pos = 0
        nf = 0
        for s in range(interval.shape[1]):
            iv = interval[lk, s]
            if iv <= 0.0 or reached < next_due[lk, s]:
                continue
            nd = next_due[lk, s] + iv
            if nd <= reached:
                nd = t + iv
            next_due[lk, s] = nd
            if not stream_values(s, kin[v], vf, vi):
                continue
            pos += write_frame(
                out[lk], pos, s, head, items, vf, vi, seq[lk],
                links[lk, LT_SYSID], links[lk, LT_COMPID], links[lk, LT_SIGNED] != 0,
            )  # fmt: skip
            seq[lk] = (seq[lk] + 1) & 0xFF
            nf += 1
            ends[lk, nf] = pos
        ends[lk, 0] = nf
        if nf:
            sent[total, 0], sent[total, 1], sent[total, 2] = lk, nf, pos
            total += 1
    return total


# --- Python side ---------------------------------------------------------------------------------
class KinematicWire:
    """The kinematic telemetry of one emulator's vehicles: their constants, every link's schedule
    of :data:`KIN_STREAMS` and sequence number, and the kernel call per tick (:meth:`tick`).

    Built before the vehicles; each vehicle registers itself (:meth:`add_vehicle`) and its links
    (:meth:`add_link`, which hands the link its sequence counter and the link's stream table
    its schedule rows).
    """

    def __init__(self, state: np.ndarray, omega: np.ndarray, n_links: int) -> None:
        n = state.shape[0]
        self.state = state
        self.omega = omega
        self.kin = np.zeros((n, NKV))
        self.vp = np.zeros((n, NVP))
        self.links = np.zeros((n_links, 4), dtype=np.int64)
        self.seq = np.zeros(n_links, dtype=np.int64)
        self.interval = np.zeros((n_links, N_KIN))
        self.next_due = np.zeros((n_links, N_KIN))
        self.out = np.zeros((n_links, LINK_CAPACITY), dtype=np.uint8)
        self.ends = np.zeros((n_links, N_KIN + 1), dtype=np.int64)
        self.sent = np.zeros((n_links, 3), dtype=np.int64)
        self._link: list[Any] = [None] * n_links
        self._counters: list[Any] = [None] * n_links
        self._signing: list[SigningState | None] = [None] * n_links
        self._n_links = 0

    def add_vehicle(
        self,
        i: int,
        origin: _geo.GeoPoint,
        start_unix_s: float,
        home_alt_m: float,
        boot_time_s: float,
        local_before_ready: bool,
        omega_max_sq: float,
    ) -> None:
        """Vehicle ``i``'s constants: local origin, clock start, home altitude, boot time,
        whether LOCAL_POSITION_NED is sent before the boot time has passed, and the sum of
        squared rotor speeds (rad^2/s^2) at full throttle."""
        self.vp[i] = (
            origin.lat_deg, origin.lon_deg, origin.alt_m, start_unix_s, home_alt_m, boot_time_s,
            1.0 if local_before_ready else 0.0, omega_max_sq,
        )  # fmt: skip

    def add_link(self, link: Link, vehicle: int, sysid: int, compid: int, counters: Any) -> int:
        """Register ``link`` of ``vehicle``; returns its row (schedule rows ``interval[row]``,
        ``next_due[row]``). From here the link takes its sequence numbers from :attr:`seq`."""
        row = self._n_links
        self._n_links += 1
        self.links[row] = (vehicle, sysid, compid, 0)
        self._link[row] = link
        self._counters[row] = counters
        link.bind_seq(self.seq, row)
        return row

    def set_signing(self, row: int, signing: SigningState | None) -> None:
        """Frames of link ``row`` are signed with ``signing`` (None: unsigned)."""
        self._signing[row] = signing
        self.links[row, LT_SIGNED] = 0 if signing is None else 1

    def refresh(self, i: int, t: float) -> np.ndarray:
        """Vehicle ``i``'s kinematic vector at ``t`` (computed now; the row of :attr:`kin`)."""
        kinematics(self.state, self.omega, i, t, self.vp, self.kin)
        return self.kin[i]

    def compile(self) -> None:
        """Compile (or load from numba's cache) every compiled function before the scheduler
        runs them: calls on copies, with nothing due, that change nothing. If the cache was
        built from other sources of the inlined modules (:data:`DEPS_STAMP`), recompile all."""
        kin = self.kin.copy()
        vf = np.zeros(MAX_VALUES)
        vi = np.zeros(MAX_VALUES, dtype=np.int64)
        buf = np.zeros(MAX_FRAME, dtype=np.uint8)
        self._call(
            0.0, kin, self.seq.copy(), np.zeros_like(self.interval), self.next_due.copy(),
            self.ends.copy(), self.sent.copy(),
        )  # fmt: skip
        if self.state.shape[0]:
            kinematics(self.state, self.omega, 0, 0.0, self.vp, kin)
        stream_values(S_ATTITUDE, kin[0] if len(kin) else np.zeros(NKV), vf, vi)
        write_frame(buf, 0, S_ATTITUDE, LAYOUT_HEAD, LAYOUT_ITEMS, vf, vi, 0, 1, 1, False)
        if compiled_stamp() != DEPS_STAMP:  # pragma: no cover - only after editing geo/units
            for f in (compiled_stamp, kinematics, stream_values, write_frame, tick_kernel):
                f.recompile()

    def tick(self, t: float) -> None:
        """Send every due kinematic frame of tick time ``t``: queued on its link after what the
        vehicles queued for this tick, so sequence numbers stay in wire order."""
        n = self._call(t, self.kin, self.seq, self.interval, self.next_due, self.ends, self.sent)
        if n <= 0:
            return
        out = self.out
        for row, nf, end in self.sent[:n].tolist():
            block = out[row, :end].tobytes()
            signing = self._signing[row]
            if signing is not None:
                block = self._signed(block, self.ends[row, 1 : nf + 1].tolist(), signing)
            self._link[row].queue(block, nf)
            self._counters[row].tx_frames += nf

    def _call(
        self,
        t: float,
        kin: np.ndarray,
        seq: np.ndarray,
        interval: np.ndarray,
        next_due: np.ndarray,
        ends: np.ndarray,
        sent: np.ndarray,
    ) -> int:
        args = (
            self.state, self.omega, kin, self.vp, self.links, seq, interval, next_due, LAYOUT_HEAD,
            LAYOUT_ITEMS, self.out, ends, sent,
        )  # fmt: skip
        return tick_kernel(t, *args)

    @staticmethod
    def _signed(block: bytes, ends: list[int], signing: SigningState) -> bytes:
        parts = []
        start = 0
        for end in ends:
            frame = block[start:end]
            parts.append(frame + signing.signature_block(frame))
            start = end
        return b"".join(parts)


# --- the Python encoders of the kinematic streams ------------------------------------------------
def encoder(name: str):
    """``telemetry.STREAMS``' encoder of kinematic stream ``name``: a ``Snapshot``'s kinematic
    fields -> the message's field values in declaration order (None: nothing to send)."""
    from fcdapf_mav.emulator.telemetry import KV_FIELDS

    s = KIN_STREAMS.index(name)
    lay = LAYOUTS[s]
    getters = [operator.attrgetter(f) for f in KV_FIELDS]

    def encode(snap: Any) -> list | None:
        k = np.array([float(g(snap)) for g in getters])
        vf = np.zeros(MAX_VALUES)
        vi = np.zeros(MAX_VALUES, dtype=np.int64)
        if not stream_values(s, k, vf, vi):
            return None
        values: list = []
        for start, count, is_array, is_float in lay.decl:
            src = vf if is_float else vi
            items = [float(x) if is_float else int(x) for x in src[start : start + count]]
            values.append(items if is_array else items[0])
        return values

    encode.__name__ = f"enc_{name.lower()}"
    encode.__doc__ = f"{name}: :func:`fcdapf_mav.emulator.wire_kernel.stream_values`."
    return encode


__all__ = [
    "DEPS_STAMP",
    "KIN_STREAMS",
    "LAYOUTS",
    "KinematicWire",
    "encoder",
    "kinematics",
    "layout_table",
    "stream_values",
    "tick_kernel",
    "write_frame",
]

"""Telemetry: what each streamed message carries, default rates, and per-link stream scheduling.

A ``Snapshot`` is one vehicle's state at one scheduler tick, already in MAVLink units and frames
(filled by the vehicle only on a tick a status stream is due, and then only the parts that
stream reads: ``StreamDef.reads``). Each ``enc_*`` function turns a snapshot into the message's
field values in declaration order; ``codec.packer`` packs them. The kinematic streams (those
that read only the motion, ``StreamDef.status`` False) are scheduled, encoded and framed for
every link in one compiled call per tick (:mod:`.wire_kernel`); their encoders here call that
module's :func:`~.wire_kernel.stream_values`, the one definition of their content.

Default rates are PX4's onboard link (``mavlink_main.cpp``, mode ``onboard``, as measured on PX4
SITL) for the PX4 flavour; the ArduPilot flavour, like Copter on its own serial port, sends only
HEARTBEAT (and a TIMESYNC every 10 s) until a client asks (SET_MESSAGE_INTERVAL or
REQUEST_DATA_STREAM).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fcdapf_mav.emulator import wire_kernel as wk
from fcdapf_mav.emulator.codec import PayloadPacker, packer
from fcdapf_mav.emulator.units import clamp16 as _clamp16

UINT16_MAX = 65535
INT16_MAX = 32767

# MAV_SYS_STATUS_SENSOR bits
SENSOR_GYRO = 0x01
SENSOR_ACCEL = 0x02
SENSOR_MAG = 0x04
SENSOR_ABS_PRESSURE = 0x08
SENSOR_GPS = 0x20
SENSOR_ANGULAR_RATE_CONTROL = 0x400
SENSOR_ATTITUDE_STABILIZATION = 0x800
SENSOR_YAW_POSITION = 0x1000
SENSOR_Z_ALTITUDE_CONTROL = 0x2000
SENSOR_XY_POSITION_CONTROL = 0x4000
SENSOR_MOTOR_OUTPUTS = 0x8000
SENSOR_AHRS = 0x200000
SENSOR_BATTERY = 0x2000000
SENSOR_PREARM_CHECK = 0x10000000

SENSORS_PRESENT = (
    SENSOR_GYRO
    | SENSOR_ACCEL
    | SENSOR_MAG
    | SENSOR_ABS_PRESSURE
    | SENSOR_GPS
    | SENSOR_ANGULAR_RATE_CONTROL
    | SENSOR_ATTITUDE_STABILIZATION
    | SENSOR_YAW_POSITION
    | SENSOR_Z_ALTITUDE_CONTROL
    | SENSOR_XY_POSITION_CONTROL
    | SENSOR_MOTOR_OUTPUTS
    | SENSOR_AHRS
    | SENSOR_BATTERY
    | SENSOR_PREARM_CHECK
)
"""Everything the emulated autopilot has; all of it enabled and, once booted, healthy."""
SENSORS_NOT_READY = SENSOR_GPS | SENSOR_AHRS | SENSOR_PREARM_CHECK
"""Health bits that stay clear until the boot time has passed (no GPS fix / EKF yet)."""


@dataclass(slots=True)
class Snapshot:
    """One vehicle at one tick, in MAVLink units (SI unless the name says otherwise)."""

    t_s: float = 0.0
    boot_ms: int = 0
    usec: int = 0
    unix_usec: int = 0
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    vn_m_s: float = 0.0
    ve_m_s: float = 0.0
    vd_m_s: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    p_rad_s: float = 0.0
    q_rad_s: float = 0.0
    r_rad_s: float = 0.0
    lat_e7: int = 0
    lon_e7: int = 0
    alt_amsl_m: float = 0.0
    home_lat_e7: int = 0
    home_lon_e7: int = 0
    home_alt_m: float = 0.0
    home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Home in the local frame (m NED): zero when the local origin is the start point."""
    mav_type: int = 2
    autopilot: int = 12
    base_mode: int = 1
    custom_mode: int = 0
    system_status: int = 3
    landed_state: int = 1
    vtol_state: int = 0
    sensors_health: int = SENSORS_PRESENT
    gps_fix: int = 3
    satellites: int = 12
    batt_voltage_v: float = 16.8
    batt_current_a: float = 0.0
    batt_remaining_pct: int = 100
    batt_consumed_mah: float = 0.0
    batt_energy_j: float = 0.0
    batt_time_remaining_s: int = 0
    throttle_pct: int = 0
    drop_rate_comm: int = 0
    errors_comm: int = 0
    local_valid: bool = True
    """LOCAL_POSITION_NED may be sent (ArduPilot: only once its EKF has an origin)."""
    target: tuple[int, int, tuple[float, ...]] | None = None
    """Last accepted setpoint: (frame, type_mask, (x, y, z, vx, vy, vz, afx, afy, afz, yaw,
    yaw_rate)) in local NED of this vehicle."""


KV_FIELDS: tuple[str, ...] = (
    "t_s", "boot_ms", "usec", "unix_usec", "north_m", "east_m", "down_m", "vn_m_s", "ve_m_s",
    "vd_m_s", "roll_rad", "pitch_rad", "yaw_rad", "p_rad_s", "q_rad_s", "r_rad_s", "lat_e7",
    "lon_e7", "alt_amsl_m", "home_alt_m", "local_valid", "gps_fix", "satellites", "throttle_pct",
)  # fmt: skip
"""The Snapshot's kinematic fields in the order of ``wire_kernel``'s kinematic vector
(``KV_*``)."""
KINEMATIC_FIELDS: frozenset[str] = frozenset(KV_FIELDS)
"""The Snapshot fields ``snapshot.fill_kinematics`` writes; a stream whose ``status`` is False
reads no other (tests/emulator/test_snapshot_split.py checks each)."""

# The parts of a Snapshot, each filled on its own (``snapshot.PARTS``) and at most once per
# vehicle instant: a stream names the parts it reads (``StreamDef.reads``), so a tick that sends
# only the target echo does not also work out the battery, the link errors and the modes.
PART_KIN = "kin"
"""The motion: :data:`KINEMATIC_FIELDS` (first: the target echo reads the position)."""
PART_MODE = "mode"
"""autopilot, base_mode, custom_mode, system_status."""
PART_HEALTH = "health"
"""sensors_health, errors_comm, drop_rate_comm."""
PART_BATTERY = "battery"
"""The ``batt_*`` fields."""
PART_LANDED = "landed"
"""landed_state, vtol_state."""
PART_HOME = "home"
"""home_lat_e7, home_lon_e7, home_ned_m (home_alt_m is kinematic)."""
PART_TARGET = "target"
"""target."""
SNAPSHOT_PARTS: tuple[str, ...] = (
    PART_KIN, PART_MODE, PART_HEALTH, PART_BATTERY, PART_LANDED, PART_HOME, PART_TARGET,
)  # fmt: skip
"""Every part, in the order they are filled."""


# --- encoders: field values in declaration order -----------------------------------------------
def enc_heartbeat(s: Snapshot) -> list:
    """HEARTBEAT (0)."""
    return [s.mav_type, s.autopilot, s.base_mode, s.custom_mode, s.system_status, 3]


def enc_sys_status(s: Snapshot) -> list:
    """SYS_STATUS (1): sensor bits, battery, comm errors (our drop counters)."""
    return [
        SENSORS_PRESENT,
        SENSORS_PRESENT,
        s.sensors_health,
        150,
        int(s.batt_voltage_v * 1000.0),
        _clamp16(s.batt_current_a * 100.0),
        s.batt_remaining_pct,
        s.drop_rate_comm,
        s.errors_comm & 0xFFFF,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    ]


def enc_battery_status(s: Snapshot) -> list:
    """BATTERY_STATUS (147): pack voltage in cell 0 (cells not measured), hJ energy."""
    volts = [int(s.batt_voltage_v * 1000.0)] + [UINT16_MAX] * 9
    return [
        0,
        1,
        3,
        INT16_MAX,
        volts,
        _clamp16(s.batt_current_a * 100.0),
        int(s.batt_consumed_mah),
        int(s.batt_energy_j / 100.0),
        s.batt_remaining_pct,
        s.batt_time_remaining_s,
        1 if s.batt_remaining_pct > 15 else 2,
        (0, 0, 0, 0),
        0,
        0,
    ]


def enc_extended_sys_state(s: Snapshot) -> list:
    """EXTENDED_SYS_STATE (245)."""
    return [s.vtol_state, s.landed_state]


def enc_home_position(s: Snapshot) -> list:
    """HOME_POSITION (242): home is the vehicle's start point; x, y, z its local position."""
    return [
        s.home_lat_e7,
        s.home_lon_e7,
        int(s.home_alt_m * 1000.0),
        *s.home_ned_m,
        (1.0, 0.0, 0.0, 0.0),
        0.0,
        0.0,
        0.0,
        s.usec,
    ]


def enc_position_target_local_ned(s: Snapshot) -> list | None:
    """POSITION_TARGET_LOCAL_NED (85): the setpoint in force (None: nothing to echo)."""
    if s.target is None:
        return None
    frame, type_mask, v = s.target
    return [s.boot_ms, frame, type_mask, *v]


Encoder = Callable[[Snapshot], "list | None"]


@dataclass(frozen=True)
class StreamDef:
    """One streamable message: encoder, default rates (Hz) of the two flavours, and the parts of
    the snapshot its encoder reads."""

    name: str
    encode: Encoder
    px4_hz: float
    ardupilot_hz: float
    reads: tuple[str, ...] = (PART_KIN,)
    """The :data:`SNAPSHOT_PARTS` the encoder reads, in their order (tests/emulator/
    test_snapshot_split.py checks that it reads nothing else)."""

    @property
    def status(self) -> bool:
        """The encoder reads status fields, not only :data:`KINEMATIC_FIELDS` (a compiled
        kinematic stream of :mod:`.wire_kernel` when False)."""
        return self.reads != (PART_KIN,)


STREAMS: tuple[StreamDef, ...] = (
    StreamDef("HEARTBEAT", enc_heartbeat, 1.0, 1.0, (PART_MODE,)),
    StreamDef("SYS_STATUS", enc_sys_status, 5.0, 0.0, (PART_HEALTH, PART_BATTERY)),
    StreamDef("SYSTEM_TIME", wk.encoder("SYSTEM_TIME"), 1.0, 0.0),
    StreamDef("GPS_RAW_INT", wk.encoder("GPS_RAW_INT"), 10.0, 0.0),
    StreamDef("ATTITUDE", wk.encoder("ATTITUDE"), 100.0, 0.0),
    StreamDef("ATTITUDE_QUATERNION", wk.encoder("ATTITUDE_QUATERNION"), 50.0, 0.0),
    StreamDef("LOCAL_POSITION_NED", wk.encoder("LOCAL_POSITION_NED"), 30.0, 0.0),
    StreamDef("GLOBAL_POSITION_INT", wk.encoder("GLOBAL_POSITION_INT"), 50.0, 0.0),
    StreamDef("VFR_HUD", wk.encoder("VFR_HUD"), 10.0, 0.0),
    StreamDef("ALTITUDE", wk.encoder("ALTITUDE"), 10.0, 0.0),
    StreamDef("BATTERY_STATUS", enc_battery_status, 0.5, 0.0, (PART_BATTERY,)),
    StreamDef("EXTENDED_SYS_STATE", enc_extended_sys_state, 5.0, 0.0, (PART_LANDED,)),
    StreamDef("HOME_POSITION", enc_home_position, 0.5, 0.0, (PART_KIN, PART_HOME)),
    StreamDef(
        "POSITION_TARGET_LOCAL_NED",
        enc_position_target_local_ned,
        10.0,
        0.0,
        (PART_KIN, PART_TARGET),
    ),
    StreamDef("EKF_STATUS_REPORT", wk.encoder("EKF_STATUS_REPORT"), 0.0, 0.0),
    StreamDef("TIMESYNC", wk.encoder("TIMESYNC"), 10.0, 0.1),
)
if tuple(d.name for d in STREAMS if not d.status) != wk.KIN_STREAMS:  # pragma: no cover
    raise RuntimeError("telemetry.STREAMS: the status=False streams must be wire_kernel's")
STREAMS_BY_ID: dict[int, StreamDef] = {packer(d.name).msgid: d for d in STREAMS}
STREAMS_BY_NAME: dict[str, StreamDef] = {d.name: d for d in STREAMS}

# ArduPilot's REQUEST_DATA_STREAM groups (GCS_MAVLINK stream ids) -> the emulated messages they
# switch (Copter 4.7, measured with MAV_DATA_STREAM_ALL; EXTENDED_SYS_STATE, HOME_POSITION and
# POSITION_TARGET_LOCAL_NED are in none: ask for them with SET_MESSAGE_INTERVAL).
AP_DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    1: (),  # RAW_SENSORS: nothing emulated
    2: ("SYS_STATUS", "GPS_RAW_INT"),  # EXTENDED_STATUS
    3: (),  # RC_CHANNELS
    6: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),  # POSITION
    10: ("ATTITUDE",),  # EXTRA1
    11: ("VFR_HUD",),  # EXTRA2
    12: ("BATTERY_STATUS", "SYSTEM_TIME", "EKF_STATUS_REPORT"),  # EXTRA3
}
AP_DATA_STREAM_GROUPS[0] = tuple(
    sorted({m for group in AP_DATA_STREAM_GROUPS.values() for m in group})
)


@dataclass(slots=True)
class _Stream:
    defn: StreamDef
    packer: PayloadPacker
    interval_s: float
    next_due_s: float


@dataclass
class StreamTable:
    """The telemetry schedule of one link of one vehicle (intervals in vehicle seconds).

    ``due(t)`` returns the status streams to send at tick time ``t``; a stream's next send time
    advances by its interval, so the average rate is exact even when it is not a multiple of the
    tick. The kinematic streams' schedule lives in ``kin_interval`` / ``kin_next_due`` (in
    ``wire_kernel.KIN_STREAMS`` order): rows of the emulator's :class:`~.wire_kernel.KinematicWire`,
    whose kernel advances them the same way.
    """

    flavour: str
    overrides_hz: dict[str, float] = field(default_factory=dict)
    kin_interval: np.ndarray = field(default_factory=lambda: np.zeros(wk.N_KIN))
    kin_next_due: np.ndarray = field(default_factory=lambda: np.zeros(wk.N_KIN))
    _streams: dict[str, _Stream] = field(default_factory=dict)
    _active: list[_Stream] = field(default_factory=list)
    """The status streams with a rate, in STREAMS order: ``due`` runs every tick and skips the
    rest."""
    _next_s: float = 0.0
    """No status stream is due before this (the status streams run at 10 Hz at most by default:
    most ticks ``due`` returns at once)."""
    on_change: Callable[[], None] | None = None
    """Called when a rate changes (a status stream may then be due before :attr:`next_due_s`
    said)."""

    def __post_init__(self) -> None:
        for d in STREAMS:
            if d.status:
                self._streams[d.name] = _Stream(d, packer(d.name), 0.0, 0.0)
        for d in STREAMS:
            self.set_default(d.name)

    def default_hz(self, name: str) -> float:
        """Default rate (Hz) of stream ``name`` in this flavour (config overrides included)."""
        if name in self.overrides_hz:
            return self.overrides_hz[name]
        d = STREAMS_BY_NAME[name]
        return d.px4_hz if self.flavour == "px4" else d.ardupilot_hz

    def set_default(self, name: str) -> None:
        """Back to the default rate."""
        self.set_rate(name, self.default_hz(name))

    def set_rate(self, name: str, hz: float, now_s: float | None = None) -> None:
        """Set stream ``name`` to ``hz`` (0 stops it); ``KeyError`` if it is not streamable.
        With ``now_s``, its next send is due then."""
        interval = 1.0 / hz if hz > 0 else 0.0
        k = _KIN_INDEX.get(name)
        if k is not None:
            self.kin_interval[k] = interval
            if now_s is not None:
                self.kin_next_due[k] = now_s
            return
        s = self._streams[name]
        s.interval_s = interval
        if now_s is not None:
            s.next_due_s = now_s
        self._active = [x for x in self._streams.values() if x.interval_s > 0.0]
        self._next_s = -math.inf  # look at every stream on the next due()
        if self.on_change is not None:
            self.on_change()

    @property
    def next_due_s(self) -> float:
        """No status stream is due before this vehicle time (-inf: look on the next tick)."""
        return self._next_s

    def interval_us(self, name: str) -> int:
        """MESSAGE_INTERVAL.interval_us: -1 stopped, else the interval in microseconds."""
        k = _KIN_INDEX.get(name)
        interval = float(self.kin_interval[k]) if k is not None else self._streams[name].interval_s
        return round(interval * 1e6) if interval > 0 else -1

    def due(self, t_s: float) -> list[_Stream]:
        """Status streams to send at tick time ``t_s`` (their next due time is advanced)."""
        reached = t_s + 1e-9
        if reached < self._next_s:
            return []
        out = []
        for s in self._active:
            if reached < s.next_due_s:
                continue
            out.append(s)
            iv = s.interval_s
            s.next_due_s += iv
            if s.next_due_s <= reached:
                s.next_due_s = t_s + iv
        self._next_s = min((s.next_due_s for s in self._active), default=math.inf)
        return out


_KIN_INDEX: dict[str, int] = {name: k for k, name in enumerate(wk.KIN_STREAMS)}


__all__ = [
    "AP_DATA_STREAM_GROUPS",
    "KINEMATIC_FIELDS",
    "PART_BATTERY",
    "PART_HEALTH",
    "PART_HOME",
    "PART_KIN",
    "PART_LANDED",
    "PART_MODE",
    "PART_TARGET",
    "SENSORS_NOT_READY",
    "SENSORS_PRESENT",
    "SNAPSHOT_PARTS",
    "STREAMS",
    "STREAMS_BY_ID",
    "STREAMS_BY_NAME",
    "Snapshot",
    "StreamDef",
    "StreamTable",
]

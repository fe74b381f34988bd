"""What the ground station knows about one vehicle, and the decoding of MAVLink into it (edge).

Positions are map-frame NED metres: the link subtracts nothing; the runner's frame alignment
(``frame_offset_ne_m``) is applied by the link when it decodes LOCAL_POSITION_NED.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, fields

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.logs.mavmodes import is_armed, mode_name

logger = logging.getLogger(__name__)

# SYS_STATUS sensor bits and ArduPilot's EKF_STATUS_REPORT flags: pymavlink's enums
SENSOR_GPS = mavlink2.MAV_SYS_STATUS_SENSOR_GPS
GPS_FIX_TYPE_3D_FIX = mavlink2.GPS_FIX_TYPE_3D_FIX
"""The least GPS_RAW_INT.fix_type a vehicle needs to be armable here (3D fix)."""
SENSOR_PREARM_CHECK = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
EKF_CONST_POS_MODE = mavlink2.EKF_CONST_POS_MODE
EKF_UNINITIALIZED = mavlink2.EKF_UNINITIALIZED
EKF_REQUIRED = (
    mavlink2.EKF_ATTITUDE
    | mavlink2.EKF_VELOCITY_HORIZ
    | mavlink2.EKF_POS_HORIZ_ABS
    | mavlink2.EKF_POS_VERT_ABS
)
"""What ArduPilot needs to arm in GUIDED: attitude, horizontal velocity, absolute position."""

LANDED_UNDEFINED = mavlink2.MAV_LANDED_STATE_UNDEFINED
LANDED_ON_GROUND = mavlink2.MAV_LANDED_STATE_ON_GROUND
LANDED_IN_AIR = mavlink2.MAV_LANDED_STATE_IN_AIR


@dataclass(frozen=True)
class VehicleState:
    """Snapshot of one vehicle; times are ground-station vehicle time (s); NaN = not yet known."""

    name: str
    sysid: int = 0
    autopilot: int = -1
    mav_type: int = -1
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    heartbeat_t_s: float = math.nan
    heartbeats: int = 0
    pos_ned_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    vel_ned_m_s: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    local_t_s: float = math.nan
    local_boot_ms: int = -1
    """``time_boot_ms`` of the latest LOCAL_POSITION_NED (the vehicle's clock)."""
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    alt_amsl_m: float = math.nan
    rel_alt_m: float = math.nan
    global_t_s: float = math.nan
    gps_fix_type: int = -1
    sensors_present: int = 0
    sensors_enabled: int = 0
    sensors_health: int = 0
    sys_status_seen: bool = False
    ekf_flags: int = -1
    landed_state: int = LANDED_UNDEFINED
    battery_remaining_pct: int = -1
    energy_j: float = math.nan
    packets: int = 0
    lost: int = 0
    rejected: int = 0
    """Telemetry messages dropped for non-finite values (the last good values are kept)."""
    link_ok: bool = False
    """Something arrived from the vehicle within ``link_loss_s`` (set by the link)."""
    last_text: str = ""

    @property
    def armed(self) -> bool:
        """Armed flag of the last heartbeat."""
        return is_armed(self.base_mode)

    @property
    def mode(self) -> str:
        """Mode name from the last heartbeat ('' before any)."""
        return (
            ""
            if self.heartbeats == 0
            else mode_name(self.autopilot, self.base_mode, self.custom_mode, self.mav_type)
        )

    @property
    def has_position(self) -> bool:
        """True once a LOCAL_POSITION_NED has arrived."""
        n, e, d = self.pos_ned_m  # math, not NumPy: read by every check of every tick
        return math.isfinite(n) and math.isfinite(e) and math.isfinite(d)

    @property
    def link_quality(self) -> float:
        """Fraction of packets received (sequence numbers), 1.0 = no loss."""
        total = self.packets + self.lost
        return self.packets / total if total else 0.0

    def with_(self, **changes: object) -> VehicleState:
        """A copy with ``changes`` applied (``TypeError`` for a name that is not a field).

        What ``dataclasses.replace`` does, without its call of ``__init__`` over every field:
        each received message makes one or two copies, and ``replace`` was the largest cost of
        a link thread's receive path (about 10 us against 1-2 us here)."""
        if not _STATE_FIELDS.issuperset(changes):
            unknown = ", ".join(sorted(set(changes) - _STATE_FIELDS))
            raise TypeError(f"VehicleState has no field {unknown}")
        new = object.__new__(VehicleState)
        d = new.__dict__
        d.update(self.__dict__)
        d.update(changes)
        return new

    def describe(self) -> str:
        """One-line description for error messages and logs."""
        p = self.pos_ned_m
        pos = "?" if not self.has_position else f"N{p[0]:.1f} E{p[1]:.1f} alt {-p[2]:.1f} m"
        return (
            f"mode {self.mode or '?'}, {'armed' if self.armed else 'disarmed'}, {pos}, "
            f"gps fix {self.gps_fix_type}, health 0x{self.sensors_health:08x}"
        )


_STATE_FIELDS = frozenset(f.name for f in fields(VehicleState))


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _rejected(s: VehicleState, mtype: str) -> dict[str, object]:
    """Count a message with non-finite fields; the planner keeps the last good state."""
    if s.rejected % 100 == 0:  # the first of each hundred, so a broken sensor cannot flood the log
        logger.warning(
            "system %d: %s with non-finite values dropped (%d so far)",
            s.sysid,
            mtype,
            s.rejected + 1,
        )
    return {"rejected": s.rejected + 1}


def decode_into(
    s: VehicleState, msg: object, t_s: float, frame_offset_ne_m: tuple[float, float]
) -> VehicleState | None:
    """Fold one message from the vehicle into its state; None if the message is irrelevant."""
    changes = decode_changes(s, msg, t_s, frame_offset_ne_m)
    return None if changes is None else s.with_(**changes)


def decode_changes(
    s: VehicleState, msg: object, t_s: float, frame_offset_ne_m: tuple[float, float]
) -> dict[str, object] | None:
    """The fields of state ``s`` one message from the vehicle changes (for one
    :meth:`VehicleState.with_` with the link's own counters); None if it is irrelevant."""
    mtype = msg.get_type()
    if mtype == "HEARTBEAT":
        if (
            msg.get_srcComponent() != mavlink2.MAV_COMP_ID_AUTOPILOT1
            or msg.type == mavlink2.MAV_TYPE_GCS
        ):
            return None
        return dict(
            autopilot=msg.autopilot,
            mav_type=msg.type,
            base_mode=msg.base_mode,
            custom_mode=msg.custom_mode,
            system_status=msg.system_status,
            heartbeat_t_s=t_s,
            heartbeats=s.heartbeats + 1,
        )
    if mtype == "LOCAL_POSITION_NED":
        if not _finite(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz):
            return _rejected(s, mtype)
        pos = np.array([msg.x + frame_offset_ne_m[0], msg.y + frame_offset_ne_m[1], msg.z])
        return dict(
            pos_ned_m=pos,
            vel_ned_m_s=np.array([msg.vx, msg.vy, msg.vz]),
            local_t_s=t_s,
            local_boot_ms=int(msg.time_boot_ms),
        )
    if mtype == "GLOBAL_POSITION_INT":
        return dict(
            lat_deg=msg.lat * 1e-7,
            lon_deg=msg.lon * 1e-7,
            alt_amsl_m=msg.alt * 1e-3,
            rel_alt_m=msg.relative_alt * 1e-3,
            global_t_s=t_s,
        )
    if mtype == "GPS_RAW_INT":
        return dict(gps_fix_type=msg.fix_type)
    if mtype == "SYS_STATUS":
        return dict(
            sensors_present=msg.onboard_control_sensors_present,
            sensors_enabled=msg.onboard_control_sensors_enabled,
            sensors_health=msg.onboard_control_sensors_health,
            sys_status_seen=True,
        )
    if mtype == "EKF_STATUS_REPORT":
        return dict(ekf_flags=msg.flags)
    if mtype == "EXTENDED_SYS_STATE":
        return dict(landed_state=msg.landed_state)
    if mtype == "BATTERY_STATUS":
        e = msg.energy_consumed * 100.0 if msg.energy_consumed not in (-1,) else math.nan
        return dict(battery_remaining_pct=msg.battery_remaining, energy_j=e)
    if mtype == "STATUSTEXT":
        return dict(last_text=str(msg.text).rstrip("\x00"))
    return None


def prearm_ok(s: VehicleState) -> bool:
    """SYS_STATUS pre-arm check bit healthy (vehicles not reporting the bit count as passing)."""
    if not s.sys_status_seen:
        return False
    if not s.sensors_present & SENSOR_PREARM_CHECK:
        return True
    return bool(s.sensors_health & SENSOR_PREARM_CHECK)


def ekf_ok(s: VehicleState) -> bool:
    """ArduPilot EKF_STATUS_REPORT: attitude, horizontal velocity and absolute position good."""
    return (
        s.ekf_flags >= 0
        and s.ekf_flags & EKF_REQUIRED == EKF_REQUIRED
        and not s.ekf_flags & (EKF_CONST_POS_MODE | EKF_UNINITIALIZED)
    )

"""MAVLink encode/decode for the ground station: small functions, the only place that packs fields.

All encoders take a pymavlink ``MAVLink`` instance (which owns the sequence number and the
source ids) and return the message object; the caller packs and sends it.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

if TYPE_CHECKING:
    from fcdapf_mav.gcs.signing import Signing

# protocol numbers: pymavlink's tables, never typed in (the emulator keeps its own on purpose)
MAV_TYPE_GCS = mavlink2.MAV_TYPE_GCS
MAV_COMP_ID_AUTOPILOT1 = mavlink2.MAV_COMP_ID_AUTOPILOT1
MAV_COMP_ID_MISSIONPLANNER = mavlink2.MAV_COMP_ID_MISSIONPLANNER
"""The ground station's component id (190), as QGroundControl and Mission Planner send."""
MAV_COMP_ID_ADSB = mavlink2.MAV_COMP_ID_ADSB
MAV_AUTOPILOT_INVALID = mavlink2.MAV_AUTOPILOT_INVALID
MAV_STATE_ACTIVE = mavlink2.MAV_STATE_ACTIVE
MAV_FRAME_LOCAL_NED = mavlink2.MAV_FRAME_LOCAL_NED
_IGNORE_ACCEL = (
    mavlink2.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
_IGNORE_VEL = (
    mavlink2.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink2.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
TYPE_MASK_POSITION_VELOCITY = _IGNORE_ACCEL | mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
"""Position + velocity feed-forward + yaw (0x09C0)."""
TYPE_MASK_POSITION = TYPE_MASK_POSITION_VELOCITY | _IGNORE_VEL
"""Position + yaw (0x09F8, MAVSDK's ``set_position_ned``)."""
TYPE_MASK_IGNORE_YAW = mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE
MAV_CMD_SET_MESSAGE_INTERVAL = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
MAV_CMD_COMPONENT_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
MAV_CMD_NAV_TAKEOFF = mavlink2.MAV_CMD_NAV_TAKEOFF
MAV_CMD_NAV_LAND = mavlink2.MAV_CMD_NAV_LAND
MAV_CMD_DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
MAV_CMD_REQUEST_MESSAGE = mavlink2.MAV_CMD_REQUEST_MESSAGE
MAV_PARAM_TYPE_REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
MAV_SEVERITY_INFO = mavlink2.MAV_SEVERITY_INFO
MAV_RESULT_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
MAV_RESULT_IN_PROGRESS = mavlink2.MAV_RESULT_IN_PROGRESS
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def result_name(result: int) -> str:
    """``TEMPORARILY_REJECTED`` for MAV_RESULT 1 (pymavlink's enum; the number if unknown)."""
    entry = mavlink2.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(result)


def command_name(command: int) -> str:
    """``COMPONENT_ARM_DISARM`` for MAV_CMD 400 (pymavlink's enum; the number if unknown)."""
    entry = mavlink2.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(command)


DECODED = frozenset(
    {
        "HEARTBEAT",
        "COMMAND_ACK",
        "PARAM_VALUE",
        "STATUSTEXT",
        "ADSB_VEHICLE",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "GPS_RAW_INT",
        "SYS_STATUS",
        "EKF_STATUS_REPORT",
        "EXTENDED_SYS_STATE",
        "BATTERY_STATUS",
    }
)
"""Every message a vehicle link reads (telemetry.decode_into, acks, parameters, traffic, the
clock); the receive path decodes only these and logs the rest undecoded. ATTITUDE is streamed for
the log (its CSV columns and plots come from the ``.tlog``) but nothing in flight reads it: it is
not decoded, which was a third of a link thread's decoding."""
TIME_STAMPED = frozenset({"LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYS_STATUS"})
"""Messages whose ``time_boot_ms`` drives a link's vehicle clock (SYS_STATUS has none: harmless)."""
SIGNING_EPOCH_UNIX_S = 1420070400
"""MAVLink 2 signing timestamps count 10 us units since 2015-01-01 00:00 UTC."""


def new_mavlink(
    sysid: int, compid: int, signing: Signing | None = None, verify: bool = False
) -> mavlink2.MAVLink:
    """A MAVLink 2 encoder (``verify=False``) or decoder (``verify=True``) with our source ids.

    With ``signing``, an encoder signs every frame (link id and a timestamp starting now); a
    decoder checks every signature, rejects replays per (link, system, component) and rejects
    unsigned frames.
    """
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.robust_parsing = True
    if signing is not None:
        sg = mav.signing
        sg.secret_key = bytes(signing.key)
        sg.link_id = signing.link_id
        sg.sign_outgoing = not verify
        sg.allow_unsigned_callback = None
        sg.timestamp = int((max(time.time(), SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * 1e5)
    return mav


def message_id(name: str) -> int:
    """MAVLink message id of a message name, e.g. ``LOCAL_POSITION_NED`` -> 32."""
    try:
        return int(getattr(mavlink2, f"MAVLINK_MSG_ID_{name}"))
    except AttributeError:
        raise ValueError(f"unknown MAVLink message {name!r}") from None


def gcs_heartbeat(mav: mavlink2.MAVLink) -> object:
    """HEARTBEAT of a ground station (type GCS, autopilot INVALID)."""
    return mav.heartbeat_encode(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE)


def command_long(
    mav: mavlink2.MAVLink, target: int, command: int, params: tuple[float, ...], confirmation: int
) -> object:
    """COMMAND_LONG to component 1 of ``target``; ``params`` are the 7 params (NaN allowed)."""
    p = tuple(params) + (0.0,) * (7 - len(params))
    return mav.command_long_encode(target, MAV_COMP_ID_AUTOPILOT1, command, confirmation, *p[:7])


def position_target(
    mav: mavlink2.MAVLink,
    target: int,
    time_boot_ms: int,
    local_ned_m: np.ndarray | tuple[float, float, float],
    vel_ned_m_s: np.ndarray | None,
    yaw_rad: float,
) -> object:
    """SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED: position (+ velocity) (+ yaw)."""
    if vel_ned_m_s is None:
        mask, vel = TYPE_MASK_POSITION, (0.0, 0.0, 0.0)
    else:
        mask, vel = TYPE_MASK_POSITION_VELOCITY, tuple(np.asarray(vel_ned_m_s, float).tolist())
    yaw = 0.0
    if math.isnan(yaw_rad):
        mask |= TYPE_MASK_IGNORE_YAW
    else:
        yaw = float(yaw_rad)
    n, e, d = (float(v) for v in local_ned_m)
    return mav.set_position_target_local_ned_encode(
        time_boot_ms & 0xFFFFFFFF,
        target,
        MAV_COMP_ID_AUTOPILOT1,
        MAV_FRAME_LOCAL_NED,
        mask,
        n,
        e,
        d,
        *vel,
        0.0,
        0.0,
        0.0,
        yaw,
        0.0,
    )


def param_set(mav: mavlink2.MAVLink, target: int, name: str, value: float) -> object:
    """PARAM_SET of a REAL32 parameter."""
    return mav.param_set_encode(
        target, MAV_COMP_ID_AUTOPILOT1, name.encode(), float(value), MAV_PARAM_TYPE_REAL32
    )


def status_text(mav: mavlink2.MAVLink, text: str) -> object:
    """STATUSTEXT (INFO), at most 50 characters."""
    return mav.statustext_encode(MAV_SEVERITY_INFO, text.encode()[:50])


def param_name(msg: object) -> str:
    """PARAM_VALUE param_id as str."""
    pid = msg.param_id
    if isinstance(pid, bytes):
        pid = pid.decode(errors="replace")
    return pid.rstrip("\x00")


def request_data_stream(mav: mavlink2.MAVLink, target: int, stream_id: int, hz: float) -> object:
    """REQUEST_DATA_STREAM: start stream group ``stream_id`` at ``hz`` (ArduPilot's SRn_ groups)."""
    rate = max(1, min(round(hz), 0xFFFF))
    return mav.request_data_stream_encode(target, MAV_COMP_ID_AUTOPILOT1, stream_id, rate, 1)

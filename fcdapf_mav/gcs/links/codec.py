"""MAVLink encode/decode for the ground station: small functions, the only place that packs fields.

All encoders take a pymavlink ``MAVLink`` instance (which owns the sequence number and the
source ids) and return the message object; the caller packs and sends it.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
MAV_FRAME_LOCAL_NED = 1
TYPE_MASK_POSITION = 0x09F8
"""Position + yaw (MAVSDK's ``set_position_ned``)."""
TYPE_MASK_POSITION_VELOCITY = 0x09C0
"""Position + velocity feed-forward + yaw."""
TYPE_MASK_IGNORE_YAW = 0x0400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_LAND = 21
MAV_CMD_DO_SET_MODE = 176
MAV_PARAM_TYPE_REAL32 = 9
MAV_SEVERITY_INFO = 6


def new_mavlink(sysid: int, compid: int) -> mavlink2.MAVLink:
    """A MAVLink 2 encoder/parser with our source ids; robust parsing on."""
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.robust_parsing = True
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
    return mav.command_long_encode(target, 1, command, confirmation, *p[:7])


def position_target(
    mav: mavlink2.MAVLink,
    target: int,
    time_boot_ms: int,
    local_ned_m: np.ndarray,
    vel_ned_m_s: np.ndarray | None,
    yaw_rad: float,
) -> object:
    """SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED: position (+ velocity) (+ yaw)."""
    if vel_ned_m_s is None:
        mask, vel = TYPE_MASK_POSITION, (0.0, 0.0, 0.0)
    else:
        mask, vel = TYPE_MASK_POSITION_VELOCITY, tuple(float(v) for v in vel_ned_m_s)
    yaw = 0.0
    if math.isnan(yaw_rad):
        mask |= TYPE_MASK_IGNORE_YAW
    else:
        yaw = float(yaw_rad)
    n, e, d = (float(v) for v in local_ned_m)
    return mav.set_position_target_local_ned_encode(
        time_boot_ms & 0xFFFFFFFF,
        target,
        1,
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
    return mav.param_set_encode(target, 1, name.encode(), float(value), MAV_PARAM_TYPE_REAL32)


def status_text(mav: mavlink2.MAVLink, text: str) -> object:
    """STATUSTEXT (INFO), at most 50 characters."""
    return mav.statustext_encode(MAV_SEVERITY_INFO, text.encode()[:50])


def param_name(msg: object) -> str:
    """PARAM_VALUE param_id as str."""
    pid = msg.param_id
    if isinstance(pid, bytes):
        pid = pid.decode(errors="replace")
    return pid.rstrip("\x00")

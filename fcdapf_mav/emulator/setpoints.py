"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT -> the controller's setpoint (``control.api``).

Pure functions: a message, the vehicle's position and heading in, a ``Setpoint`` in the vehicle's
local NED frame out (or None when the combination is not supported, as the autopilot ignores it).

type_mask bits are *ignore* flags (MAVLink POSITION_TARGET_TYPEMASK): 1/2/4 x/y/z, 8/16/32 vx/vy/vz,
64/128/256 ax/ay/az, 512 force, 1024 yaw, 2048 yaw rate. Whole vectors only: position, velocity,
acceleration, position + velocity, position + velocity + acceleration, each with yaw and/or yaw
rate (``control.api.SETPOINT_CONTENT_COMBOS``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from fcdapf_mav.control.api import (
    SETPOINT_CONTENT_COMBOS,
    SP_ACC,
    SP_POS,
    SP_VEL,
    SP_YAW,
    SP_YAW_RATE,
)
from fcdapf_mav.geo import GeoPoint, geodetic_to_ned

TM_POS = 0x007
TM_VEL = 0x038
TM_ACC = 0x1C0
TM_FORCE = 0x200
TM_YAW = 0x400
TM_YAW_RATE = 0x800

FRAME_GLOBAL = 0
FRAME_LOCAL_NED = 1
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_LOCAL_OFFSET_NED = 7
FRAME_BODY_NED = 8
FRAME_BODY_OFFSET_NED = 9
FRAME_GLOBAL_TERRAIN_ALT = 10
FRAME_GLOBAL_TERRAIN_ALT_INT = 11

GLOBAL_FRAMES_AMSL = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})
GLOBAL_FRAMES_RELATIVE = frozenset(
    {
        FRAME_GLOBAL_RELATIVE_ALT,
        FRAME_GLOBAL_RELATIVE_ALT_INT,
        FRAME_GLOBAL_TERRAIN_ALT,  # flat ground at home altitude: terrain = relative
        FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)


@dataclass(frozen=True)
class FrameRule:
    """How one local frame maps to local NED."""

    offset: bool
    """Position is relative to the vehicle's current position."""
    rotate: bool
    """Horizontal position offset, velocity and acceleration are in the heading frame."""


PX4_LOCAL_FRAMES: dict[int, FrameRule] = {
    FRAME_LOCAL_NED: FrameRule(offset=False, rotate=False),
    FRAME_BODY_NED: FrameRule(offset=True, rotate=True),
}
"""PX4 accepts LOCAL_NED and BODY_NED only."""

ARDUPILOT_LOCAL_FRAMES: dict[int, FrameRule] = {
    FRAME_LOCAL_NED: FrameRule(offset=False, rotate=False),
    FRAME_LOCAL_OFFSET_NED: FrameRule(offset=True, rotate=False),
    FRAME_BODY_NED: FrameRule(offset=True, rotate=True),
    FRAME_BODY_OFFSET_NED: FrameRule(offset=True, rotate=True),
}
"""ArduPilot Copter's GUIDED frames: BODY_NED and BODY_OFFSET_NED positions are both offsets
from the current position, rotated by the heading (measured on Copter SITL 4.7)."""


@dataclass(frozen=True)
class Setpoint:
    """A setpoint in the vehicle's local NED frame, as ``Fleet.set_setpoint`` takes it."""

    flags: int
    pos_ned: tuple[float, float, float] | None
    vel_ned: tuple[float, float, float] | None
    acc_ned: tuple[float, float, float] | None
    yaw_rad: float
    yaw_rate_rad_s: float
    type_mask: int
    """The type_mask as received (echoed in POSITION_TARGET_LOCAL_NED)."""

    @property
    def timed(self) -> bool:
        """Velocity or acceleration target (ArduPilot times these out after GUID_TIMEOUT)."""
        return bool(self.flags & (SP_VEL | SP_ACC))

    def echo_values(self) -> tuple[float, ...]:
        """(x, y, z, vx, vy, vz, afx, afy, afz, yaw, yaw_rate) for POSITION_TARGET_LOCAL_NED."""
        p = self.pos_ned or (0.0, 0.0, 0.0)
        v = self.vel_ned or (0.0, 0.0, 0.0)
        a = self.acc_ned or (0.0, 0.0, 0.0)
        yaw = self.yaw_rad if math.isfinite(self.yaw_rad) else 0.0
        rate = self.yaw_rate_rad_s if math.isfinite(self.yaw_rate_rad_s) else 0.0
        return (*p, *v, *a, yaw, rate)


def flags_from_type_mask(type_mask: int) -> int | None:
    """``SP_*`` flags for a type_mask, or None if the combination is unsupported.

    FORCE_SET (0x200) turns the acceleration into a force: refused only when acceleration is
    used. With acceleration ignored it is harmless, as in PX4 and ArduPilot (common scripts send
    0x0FF8 for "position only")."""
    if type_mask & TM_FORCE and type_mask & TM_ACC != TM_ACC:
        return None
    flags = 0
    for bits, flag in ((TM_POS, SP_POS), (TM_VEL, SP_VEL), (TM_ACC, SP_ACC)):
        used = type_mask & bits
        if used == 0:
            flags |= flag
        elif used != bits:
            return None  # per-axis mixes are not emulated
    if flags not in SETPOINT_CONTENT_COMBOS:
        return None
    if not type_mask & TM_YAW:
        flags |= SP_YAW
    if not type_mask & TM_YAW_RATE:
        flags |= SP_YAW_RATE
    return flags


def _rot(x: float, y: float, yaw: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x - s * y, s * x + c * y


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def local_setpoint(
    frame: int,
    type_mask: int,
    xyz: tuple[float, float, float],
    vxyz: tuple[float, float, float],
    axyz: tuple[float, float, float],
    yaw: float,
    yaw_rate: float,
    rules: dict[int, FrameRule],
    pos_ned: tuple[float, float, float],
    heading_rad: float,
) -> Setpoint | None:
    """Setpoint of a SET_POSITION_TARGET_LOCAL_NED (fields in message units: m, m/s, m/s^2,
    rad, rad/s); None for an unsupported frame or type_mask or a non-finite used field."""
    rule = rules.get(frame)
    flags = flags_from_type_mask(type_mask)
    if rule is None or flags is None:
        return None
    pos = vel = acc = None
    if flags & SP_POS:
        if not _finite(*xyz):
            return None
        x, y, z = xyz
        if rule.rotate:
            x, y = _rot(x, y, heading_rad)
        if rule.offset:
            x, y, z = x + pos_ned[0], y + pos_ned[1], z + pos_ned[2]
        pos = (x, y, z)
    if flags & SP_VEL:
        if not _finite(*vxyz):
            return None
        vx, vy = _rot(vxyz[0], vxyz[1], heading_rad) if rule.rotate else vxyz[:2]
        vel = (vx, vy, vxyz[2])
    if flags & SP_ACC:
        if not _finite(*axyz):
            return None
        ax, ay = _rot(axyz[0], axyz[1], heading_rad) if rule.rotate else axyz[:2]
        acc = (ax, ay, axyz[2])
    if flags & SP_YAW and not math.isfinite(yaw):
        flags &= ~SP_YAW
    if flags & SP_YAW_RATE and not math.isfinite(yaw_rate):
        flags &= ~SP_YAW_RATE
    return Setpoint(flags, pos, vel, acc, yaw, yaw_rate, type_mask)


def global_setpoint(
    frame: int,
    type_mask: int,
    lat_e7: int,
    lon_e7: int,
    alt_m: float,
    vxyz: tuple[float, float, float],
    axyz: tuple[float, float, float],
    yaw: float,
    yaw_rate: float,
    home: GeoPoint,
) -> Setpoint | None:
    """Setpoint of a SET_POSITION_TARGET_GLOBAL_INT, converted into local NED about ``home``
    (the vehicle's local origin). Velocities and accelerations are already NED."""
    if frame in GLOBAL_FRAMES_AMSL:
        amsl = alt_m
    elif frame in GLOBAL_FRAMES_RELATIVE:
        amsl = home.alt_m + alt_m
    else:
        return None
    flags = flags_from_type_mask(type_mask)
    if flags is None:
        return None
    pos = None
    if flags & SP_POS:
        if not math.isfinite(alt_m) or not (-900_000_000 <= lat_e7 <= 900_000_000):
            return None
        pos = geodetic_to_ned(lat_e7 * 1e-7, lon_e7 * 1e-7, amsl, home)
    return local_setpoint(
        FRAME_LOCAL_NED,
        type_mask,
        pos if pos is not None else (0.0, 0.0, 0.0),
        vxyz,
        axyz,
        yaw,
        yaw_rate,
        {FRAME_LOCAL_NED: FrameRule(False, False)},
        (0.0, 0.0, 0.0),
        0.0,
    )


def setpoint_from_message(
    msg: Any,
    rules: dict[int, FrameRule],
    pos_ned: tuple[float, float, float],
    heading_rad: float,
    origin: GeoPoint,
) -> Setpoint | None:
    """Setpoint of a SET_POSITION_TARGET_LOCAL_NED (84) or SET_POSITION_TARGET_GLOBAL_INT (86)
    message, with the flavour's local-frame ``rules``; None when it cannot be used."""
    vel = (msg.vx, msg.vy, msg.vz)
    acc = (msg.afx, msg.afy, msg.afz)
    if msg.get_msgId() == 84:
        return local_setpoint(
            msg.coordinate_frame,
            msg.type_mask,
            (msg.x, msg.y, msg.z),
            vel,
            acc,
            msg.yaw,
            msg.yaw_rate,
            rules,
            pos_ned,
            heading_rad,
        )
    return global_setpoint(
        msg.coordinate_frame,
        msg.type_mask,
        msg.lat_int,
        msg.lon_int,
        msg.alt,
        vel,
        acc,
        msg.yaw,
        msg.yaw_rate,
        origin,
    )


__all__ = [
    "ARDUPILOT_LOCAL_FRAMES",
    "PX4_LOCAL_FRAMES",
    "FrameRule",
    "Setpoint",
    "flags_from_type_mask",
    "global_setpoint",
    "local_setpoint",
    "setpoint_from_message",
]

"""Unit conversions of the telemetry encoders, in plain ``math`` so that numba compiles the same
source into the kinematic-telemetry kernel (:mod:`.wire_kernel`) that Python runs for the
status streams (:mod:`.telemetry`)."""

from __future__ import annotations

import math


def quaternion_from_euler(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float, float]:
    """(w, x, y, z) of Z-Y-X Euler angles (rad), as ATTITUDE_QUATERNION's q1..q4."""
    cr, sr = math.cos(roll * 0.5), math.sin(roll * 0.5)
    cp, sp = math.cos(pitch * 0.5), math.sin(pitch * 0.5)
    cy, sy = math.cos(yaw * 0.5), math.sin(yaw * 0.5)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def cdeg_heading(yaw: float) -> int:
    """Heading in centidegrees [0, 36000) of a yaw (rad)."""
    return round(math.degrees(yaw) * 100.0) % 36000


def clamp16(v: float) -> int:
    """``v`` rounded to the nearest int16."""
    return max(-32768, min(32767, round(v)))


__all__ = ["cdeg_heading", "clamp16", "quaternion_from_euler"]

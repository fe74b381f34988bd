"""Flight-mode names from HEARTBEAT fields, for PX4 and ArduPilot Copter (decode side only).

PX4: ``custom_mode = main << 16 | sub << 24``; ArduPilot Copter: ``custom_mode`` is the mode number.
Values from /work/shared/mavlink-vehicle.md (PX4 ``px4_custom_mode.h``, ArduCopter ``mode.h``).
"""

from __future__ import annotations

MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_GCS = 6
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

PX4_MAIN_MODES = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",
}
PX4_AUTO_SUB_MODES = {
    1: "READY",
    2: "TAKEOFF",
    3: "LOITER",
    4: "MISSION",
    5: "RTL",
    6: "LAND",
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
}
ARDUCOPTER_MODES = {
    0: "STABILIZE",
    1: "ACRO",
    2: "ALT_HOLD",
    3: "AUTO",
    4: "GUIDED",
    5: "LOITER",
    6: "RTL",
    7: "CIRCLE",
    9: "LAND",
    16: "POSHOLD",
    17: "BRAKE",
    21: "SMART_RTL",
}

OFFBOARD_LIKE = frozenset({"OFFBOARD", "GUIDED"})
"""Modes in which the vehicle follows external setpoints."""


def px4_mode_name(custom_mode: int) -> str:
    """PX4 mode name, e.g. ``OFFBOARD`` or ``AUTO.LOITER``, from the HEARTBEAT custom_mode."""
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    name = PX4_MAIN_MODES.get(main)
    if name is None:
        return f"Mode({custom_mode})"
    if name == "AUTO":
        return f"AUTO.{PX4_AUTO_SUB_MODES.get(sub, str(sub))}"
    return name


def mode_name(autopilot: int, base_mode: int, custom_mode: int) -> str:
    """Human mode name from a HEARTBEAT's ``autopilot``, ``base_mode`` and ``custom_mode``."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return px4_mode_name(custom_mode)
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUCOPTER_MODES.get(custom_mode, f"Mode({custom_mode})")
    if base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return f"Mode({custom_mode})"
    return f"Mode(0x{base_mode:02x})"


def is_armed(base_mode: int) -> bool:
    """True if the HEARTBEAT base_mode has MAV_MODE_FLAG_SAFETY_ARMED."""
    return bool(base_mode & MAV_MODE_FLAG_SAFETY_ARMED)


def is_vehicle_heartbeat(msg_type: int, autopilot: int, compid: int) -> bool:
    """True for an autopilot's HEARTBEAT (component 1, not a GCS, not MAV_AUTOPILOT_INVALID)."""
    return compid == 1 and msg_type != MAV_TYPE_GCS and autopilot != MAV_AUTOPILOT_INVALID

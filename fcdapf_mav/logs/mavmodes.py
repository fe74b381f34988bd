"""Flight-mode names and HEARTBEAT tests, for PX4 and ArduPilot (decode side only).

Every number and name here comes from pymavlink, so this module says nothing about the protocol
that pymavlink does not: the ``MAV_*`` constants from its ``common`` dialect, the PX4 main and AUTO
sub-mode numbers from its ``mavutil.PX4_CUSTOM_*`` constants with the names its
``interpret_px4_mode`` gives them, and the ArduPilot mode tables of
``mavutil.mode_mapping_bynumber`` (ArduCopter's is ``mavutil.mode_mapping_acm``).

Names: PX4 encodes ``custom_mode = main << 16 | sub << 24``; a main mode is named as PX4 names it
(``OFFBOARD``, ``POSCTL``), an AUTO sub-mode as ``AUTO.<SUB>`` (``AUTO.LOITER``, ``AUTO.LAND``),
the spelling QGroundControl uses; ``interpret_px4_mode`` itself drops the ``AUTO.`` prefix
(``LOITER``), which would hide that Hold, Land and Return are AUTO sub-modes. ArduPilot's
``custom_mode`` is the mode number in the table of the vehicle's type.
"""

from __future__ import annotations

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

MAV_AUTOPILOT_GENERIC = mavlink.MAV_AUTOPILOT_GENERIC
MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
MAV_AUTOPILOT_INVALID = mavlink.MAV_AUTOPILOT_INVALID
MAV_AUTOPILOT_PX4 = mavlink.MAV_AUTOPILOT_PX4
MAV_TYPE_GCS = mavlink.MAV_TYPE_GCS
MAV_TYPE_QUADROTOR = mavlink.MAV_TYPE_QUADROTOR
MAV_COMP_ID_AUTOPILOT1 = mavlink.MAV_COMP_ID_AUTOPILOT1
MAV_MODE_FLAG_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

_MAIN_PREFIX = "PX4_CUSTOM_MAIN_MODE_"
_AUTO_SUB_PREFIX = "PX4_CUSTOM_SUB_MODE_AUTO_"


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT ``custom_mode`` of a PX4 main / sub mode (PX4's ``px4_custom_mode`` union: the
    main mode in byte 2, the sub mode in byte 3); the ground station encodes with this too."""
    return (main << 16) | (sub << 24)


def _pymavlink_px4_name(custom_mode: int, fallback: str) -> str:
    name = mavutil.interpret_px4_mode(0, custom_mode)
    return fallback if name == "UNKNOWN" else name


PX4_MAIN_MODES: dict[int, str] = {
    value: _pymavlink_px4_name(px4_custom_mode(value), name.removeprefix(_MAIN_PREFIX))
    for name, value in vars(mavutil).items()
    if name.startswith(_MAIN_PREFIX)
}
"""PX4 main mode number -> name: pymavlink's ``PX4_CUSTOM_MAIN_MODE_*`` numbers, named as its
``interpret_px4_mode`` names them."""
PX4_AUTO_SUB_MODES: dict[int, str] = {
    value: _pymavlink_px4_name(
        px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_AUTO, value),
        name.removeprefix(_AUTO_SUB_PREFIX),
    )
    for name, value in vars(mavutil).items()
    if name.startswith(_AUTO_SUB_PREFIX)
}
"""PX4 AUTO sub-mode number -> name: pymavlink's ``PX4_CUSTOM_SUB_MODE_AUTO_*`` numbers, named
as ``interpret_px4_mode`` names them (``READY``, which it does not name, by its constant)."""
ARDUCOPTER_MODES: dict[int, str] = dict(mavutil.mode_mapping_acm)
"""ArduCopter mode number -> name (pymavlink's ``mode_mapping_acm``)."""

OFFBOARD_LIKE = frozenset({PX4_MAIN_MODES[mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD], "GUIDED"})
"""Modes in which the vehicle follows external setpoints (PX4 OFFBOARD, ArduPilot GUIDED)."""


def px4_mode_name(custom_mode: int) -> str:
    """PX4 mode name, e.g. ``OFFBOARD`` or ``AUTO.LOITER``, from the HEARTBEAT custom_mode.

    An unknown main mode gives ``Mode(<custom_mode>)``, an unknown AUTO sub-mode ``AUTO.<sub>``.
    """
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    name = PX4_MAIN_MODES.get(main)
    if name is None:
        return f"Mode({custom_mode})"
    if main == mavutil.PX4_CUSTOM_MAIN_MODE_AUTO:
        return f"AUTO.{PX4_AUTO_SUB_MODES.get(sub, str(sub))}"
    return name


def ardupilot_mode_name(custom_mode: int, mav_type: int = MAV_TYPE_QUADROTOR) -> str:
    """ArduPilot mode name of ``custom_mode`` for a vehicle of HEARTBEAT ``type`` ``mav_type``.

    Unknown vehicle types use ArduCopter's table (this project flies multirotors); an unknown
    number gives ``Mode(<custom_mode>)``.
    """
    table = mavutil.mode_mapping_bynumber(mav_type) or ARDUCOPTER_MODES
    return table.get(custom_mode, f"Mode({custom_mode})")


def mode_name(
    autopilot: int, base_mode: int, custom_mode: int, mav_type: int = MAV_TYPE_QUADROTOR
) -> str:
    """Human mode name from a HEARTBEAT's ``autopilot``, ``base_mode``, ``custom_mode`` (and
    ``type``, which only ArduPilot needs: its mode numbers differ between copter, plane, rover)."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return px4_mode_name(custom_mode)
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ardupilot_mode_name(custom_mode, mav_type)
    if base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return f"Mode({custom_mode})"
    return f"Mode(0x{base_mode:02x})"


def is_armed(base_mode: int) -> bool:
    """True if the HEARTBEAT base_mode has MAV_MODE_FLAG_SAFETY_ARMED."""
    return bool(base_mode & MAV_MODE_FLAG_SAFETY_ARMED)


def is_vehicle_heartbeat(msg_type: int, autopilot: int, compid: int) -> bool:
    """True for an autopilot's HEARTBEAT (component 1, not a GCS, not MAV_AUTOPILOT_INVALID)."""
    return (
        compid == MAV_COMP_ID_AUTOPILOT1
        and msg_type != MAV_TYPE_GCS
        and autopilot != MAV_AUTOPILOT_INVALID
    )

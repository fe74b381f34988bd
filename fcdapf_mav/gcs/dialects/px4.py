"""PX4: OFFBOARD is main mode 6; takeoff is AUTO.TAKEOFF to MIS_TAKEOFF_ALT; Hold is AUTO.LOITER."""

from __future__ import annotations

import math

from pymavlink import mavutil

from fcdapf_mav.gcs.dialects.base import ModeRequest
from fcdapf_mav.gcs.links.codec import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
from fcdapf_mav.gcs.telemetry import (
    GPS_FIX_TYPE_3D_FIX,
    SENSOR_PREARM_CHECK,
    VehicleState,
    prearm_ok,
)
from fcdapf_mav.logs.mavmodes import px4_custom_mode

OFFBOARD = mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD
AUTO = mavutil.PX4_CUSTOM_MAIN_MODE_AUTO
AUTO_LOITER = mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LOITER


class Px4Dialect:
    """PX4 autopilot (HEARTBEAT autopilot 12)."""

    name = "px4"
    autopilot = mavutil.mavlink.MAV_AUTOPILOT_PX4
    offboard = ModeRequest(
        "OFFBOARD", MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD, 0, px4_custom_mode(OFFBOARD)
    )
    hold = ModeRequest(
        "AUTO.LOITER",
        MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        AUTO,
        AUTO_LOITER,
        px4_custom_mode(AUTO, AUTO_LOITER),
    )
    guided_before_arming = False
    takeoff_altitude_param = "MIS_TAKEOFF_ALT"
    extra_telemetry_hz: dict[str, float] = {}  # noqa: RUF012 - read only
    armable_messages = ("LOCAL_POSITION_NED", "GPS_RAW_INT", "SYS_STATUS")
    data_stream_of: dict[str, int] = {}  # noqa: RUF012 - PX4 has no stream groups

    def armable_reason(self, s: VehicleState) -> str:
        if not s.has_position:
            return "no local position estimate (LOCAL_POSITION_NED)"
        if s.gps_fix_type < GPS_FIX_TYPE_3D_FIX:
            return f"GPS fix type {s.gps_fix_type} < {GPS_FIX_TYPE_3D_FIX} (3D fix)"
        if not prearm_ok(s):
            return f"SYS_STATUS pre-arm check (0x{SENSOR_PREARM_CHECK:08x}) not healthy"
        return ""

    def takeoff_params(self, alt_m: float, s: VehicleState) -> tuple[float, ...]:
        # PX4's param7 is AMSL; NaN everywhere = "current position, MIS_TAKEOFF_ALT", as MAVSDK
        nan = math.nan
        return (nan, 0.0, 0.0, nan, nan, nan, nan)


PX4 = Px4Dialect()

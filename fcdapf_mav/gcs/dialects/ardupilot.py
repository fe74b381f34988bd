"""ArduPilot Copter: GUIDED (4) before arming; NAV_TAKEOFF param7 = altitude; EKF must be good."""

from __future__ import annotations

from pymavlink import mavutil

from fcdapf_mav.gcs.dialects.base import ModeRequest
from fcdapf_mav.gcs.links.codec import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
from fcdapf_mav.gcs.telemetry import (
    GPS_FIX_TYPE_3D_FIX,
    SENSOR_PREARM_CHECK,
    VehicleState,
    ekf_ok,
    prearm_ok,
)

_COPTER = mavutil.mode_mapping_byname(mavutil.mavlink.MAV_TYPE_QUADROTOR)
GUIDED = _COPTER["GUIDED"]
BRAKE = _COPTER["BRAKE"]


class ArduPilotDialect:
    """ArduPilot Copter (HEARTBEAT autopilot 3)."""

    name = "ardupilot"
    autopilot = mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    offboard = ModeRequest("GUIDED", MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED, 0, GUIDED)
    hold = ModeRequest("BRAKE", MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, BRAKE, 0, BRAKE)
    guided_before_arming = True
    takeoff_altitude_param = ""
    extra_telemetry_hz = {"EKF_STATUS_REPORT": 2.0}  # noqa: RUF012 - read only
    armable_messages = ("LOCAL_POSITION_NED", "GPS_RAW_INT", "EKF_STATUS_REPORT", "SYS_STATUS")
    # Copter's stream groups (which messages each carries is ArduPilot's, in GCS_Common /
    # GCS_Mavlink.cpp); EXTENDED_SYS_STATE and ATTITUDE_QUATERNION are in none
    data_stream_of = {  # noqa: RUF012 - read only
        "SYS_STATUS": mavutil.mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
        "GPS_RAW_INT": mavutil.mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
        "GLOBAL_POSITION_INT": mavutil.mavlink.MAV_DATA_STREAM_POSITION,
        "LOCAL_POSITION_NED": mavutil.mavlink.MAV_DATA_STREAM_POSITION,
        "ATTITUDE": mavutil.mavlink.MAV_DATA_STREAM_EXTRA1,
        "VFR_HUD": mavutil.mavlink.MAV_DATA_STREAM_EXTRA2,
        "BATTERY_STATUS": mavutil.mavlink.MAV_DATA_STREAM_EXTRA3,
        "EKF_STATUS_REPORT": mavutil.mavlink.MAV_DATA_STREAM_EXTRA3,
    }

    def armable_reason(self, s: VehicleState) -> str:
        if not s.has_position:
            return "no local position estimate (LOCAL_POSITION_NED)"
        if s.gps_fix_type < GPS_FIX_TYPE_3D_FIX:
            return f"GPS fix type {s.gps_fix_type} < {GPS_FIX_TYPE_3D_FIX} (3D fix)"
        if not ekf_ok(s):
            return f"EKF_STATUS_REPORT flags 0x{max(s.ekf_flags, 0):04x} lack position/velocity"
        if not prearm_ok(s):
            return f"SYS_STATUS pre-arm check (0x{SENSOR_PREARM_CHECK:08x}) not healthy"
        return ""

    def takeoff_params(self, alt_m: float, s: VehicleState) -> tuple[float, ...]:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(alt_m))


ARDUPILOT = ArduPilotDialect()

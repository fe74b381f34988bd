"""ArduPilot Copter: GUIDED (4) before arming; NAV_TAKEOFF param7 = altitude; EKF must be good."""

from __future__ import annotations

from fcdapf_mav.gcs.dialects.base import ModeRequest, register
from fcdapf_mav.gcs.telemetry import VehicleState, ekf_ok, prearm_ok

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
GUIDED = 4
BRAKE = 17


class ArduPilotDialect:
    """ArduPilot Copter (HEARTBEAT autopilot 3)."""

    name = "ardupilot"
    autopilot = 3
    offboard = ModeRequest("GUIDED", MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED, 0, GUIDED)
    hold = ModeRequest("BRAKE", MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, BRAKE, 0, BRAKE)
    guided_before_arming = True
    takeoff_altitude_param = ""

    def armable_reason(self, s: VehicleState) -> str:
        if not s.has_position:
            return "no local position estimate (LOCAL_POSITION_NED)"
        if s.gps_fix_type < 3:
            return f"GPS fix type {s.gps_fix_type} < 3 (3D fix)"
        if not ekf_ok(s):
            return f"EKF_STATUS_REPORT flags 0x{max(s.ekf_flags, 0):04x} lack position/velocity"
        if not prearm_ok(s):
            return "SYS_STATUS pre-arm check (0x10000000) not healthy"
        return ""

    def takeoff_params(self, alt_m: float, s: VehicleState) -> tuple[float, ...]:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(alt_m))


ARDUPILOT = register(ArduPilotDialect())

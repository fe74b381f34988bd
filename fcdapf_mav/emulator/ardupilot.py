"""The ArduPilot Copter flavour (4.5 behaviour of ``ArduCopter`` and ``GCS_MAVLink``).

* Modes: heartbeat ``custom_mode`` = Copter mode number; boot in STABILIZE. STABILIZE, ALT_HOLD,
  LOITER, POSHOLD and BRAKE hold position (the emulated RC sticks are centred); modes that need
  sticks or a mission (ACRO, AUTO, CIRCLE, ...) are refused with FAILED, as ``set_mode`` fails.
  Position modes (GUIDED, LOITER, RTL, POSHOLD, BRAKE) and arming need the estimator
  (``boot_time_s``). Arming in AUTO, RTL, LAND or SMART_RTL is refused.
* GUIDED: NAV_TAKEOFF (param7 = metres above home) needs GUIDED, armed and landed, else FAILED.
  Setpoints act only in GUIDED and only once flying; frames LOCAL_NED (from the EKF origin),
  LOCAL_OFFSET_NED (from the current position), BODY_NED (heading-rotated, from the origin) and
  BODY_OFFSET_NED (heading-rotated, from the current position), plus GLOBAL_INT. Position targets
  persist; velocity/acceleration targets stop (hold) after GUID_TIMEOUT without an update.
* Disarm: LAND / RTL disarm 1 s after touchdown (motor spool-down); otherwise DISARM_DELAY
  seconds on the ground (0: off). GCS failsafe: FS_GCS_ENABLE after FS_GCS_TIMEOUT without a
  heartbeat from MAV_GCS_SYSID (1, 3, 4: RTL; 5: LAND; landed: disarm).
* SET_MODE is acknowledged with COMMAND_ACK(command = 11), as ArduPilot does.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.emulator import modes
from fcdapf_mav.emulator.flavour import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_FAILED,
    Flavour,
)
from fcdapf_mav.emulator.modes import FlightMode, ModeKind
from fcdapf_mav.emulator.params import ParamSpec, ardupilot_specs
from fcdapf_mav.emulator.setpoints import ARDUPILOT_LOCAL_FRAMES, setpoint_from_message

if TYPE_CHECKING:
    from fcdapf_mav.emulator.codec import mavlink
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle

CAP_COMMAND_INT = 8
CAP_SET_POSITION_TARGET_LOCAL_NED = 128
CAP_SET_POSITION_TARGET_GLOBAL_INT = 256
CAP_MAVLINK2 = 8192
CAP_PARAM_ENCODE_C_CAST = 131072

LAND_DISARM_DELAY_S = 1.0
"""LAND / RTL disarm this long after touchdown (ArduCopter waits for the motors to spool down)."""

_POSITION_MODES = frozenset({"GUIDED", "LOITER", "RTL", "POSHOLD", "BRAKE", "SMART_RTL"})
_FS_GCS_ACTIONS: dict[int, ModeKind] = {
    1: ModeKind.RTL,
    2: ModeKind.RTL,
    3: ModeKind.RTL,
    4: ModeKind.RTL,
    5: ModeKind.LAND,
}


class ArduPilotFlavour(Flavour):
    """ArduPilot Copter."""

    name = "ardupilot"
    autopilot = 3
    bytewise_params = False
    capabilities = (
        CAP_COMMAND_INT
        | CAP_SET_POSITION_TARGET_LOCAL_NED
        | CAP_SET_POSITION_TARGET_GLOBAL_INT
        | CAP_MAVLINK2
        | CAP_PARAM_ENCODE_C_CAST
    )
    flight_sw_version = (4 << 24) | (5 << 16) | (0 << 8) | 0xFF
    refuse_result = MAV_RESULT_FAILED
    unknown_request_result = MAV_RESULT_FAILED
    set_mode_ack_command = 11
    allow_unsigned = frozenset({109})  # RADIO_STATUS
    boot_mode = modes.AP_STABILIZE
    vtol_state = 0

    def param_specs(self, sysid: int) -> list[ParamSpec]:
        """GUID_TIMEOUT, DISARM_DELAY, FS_GCS_*, MAV_GCS_SYSID, BATT_CAPACITY, SYSID_THISMAV."""
        return ardupilot_specs(sysid)

    def mode_for(self, kind: ModeKind) -> FlightMode:
        """LOITER, GUIDED (takeoff stays in GUIDED), LAND, RTL, GUIDED."""
        return {
            ModeKind.HOLD: modes.AP_LOITER,
            ModeKind.TAKEOFF: modes.AP_GUIDED,
            ModeKind.LAND: modes.AP_LAND,
            ModeKind.RTL: modes.AP_RTL,
            ModeKind.SETPOINT: modes.AP_GUIDED,
        }[kind]

    def mode_from_command(self, base_mode: float, custom: float, sub: float) -> FlightMode | None:
        """DO_SET_MODE: param2 is the Copter mode number."""
        if not math.isfinite(custom):
            return None
        return modes.AP_MODES.get(int(custom))

    def mode_from_set_mode(self, base_mode: int, custom_mode: int) -> FlightMode | None:
        """SET_MODE: custom_mode is the Copter mode number."""
        return modes.AP_MODES.get(custom_mode)

    def can_enter(self, v: EmulatedVehicle, mode: FlightMode) -> bool:
        """Runnable modes; position modes need the estimator."""
        if mode.kind is None:
            return False
        return v.position_valid or mode.name not in _POSITION_MODES

    def can_arm(self, v: EmulatedVehicle) -> bool:
        """Not in AUTO / RTL / LAND / SMART_RTL."""
        return v.mode.armable

    def takeoff(self, v: EmulatedVehicle, param7: float) -> int:
        """GUIDED takeoff to param7 metres above home: armed, landed, GUIDED, param7 > 0."""
        if v.mode.kind != ModeKind.SETPOINT or not v.armed or not v.landed:
            return MAV_RESULT_FAILED
        if not math.isfinite(param7) or param7 <= 0.0:
            return MAV_RESULT_FAILED
        v.takeoff_alt_m = param7
        v.setpoint = None
        v.set_behaviour(Behaviour.TAKEOFF, alt_m=max(0.1, param7))
        return MAV_RESULT_ACCEPTED

    def on_setpoint(self, v: EmulatedVehicle, msg: mavlink.MAVLink_message) -> None:
        """Only in GUIDED, and only once flying (ArduCopter ignores targets on the ground)."""
        if v.mode.kind != ModeKind.SETPOINT:
            v.counters.setpoints_ignored += 1
            return
        sp = setpoint_from_message(
            msg, ARDUPILOT_LOCAL_FRAMES, v.pos_ned(), v.heading_rad(), v.origin
        )
        if sp is None:
            v.counters.setpoints_rejected += 1
            return
        flying = v.armed and (not v.landed or v.behaviour == Behaviour.TAKEOFF)
        if not flying:
            v.counters.setpoints_ignored += 1
            return
        if v.apply_setpoint(sp, msg.coordinate_frame):
            v.set_behaviour(Behaviour.SETPOINT)

    def on_mode_entered(self, v: EmulatedVehicle, mode: FlightMode) -> None:
        """GUIDED holds until a takeoff or a target; other modes start their behaviour."""
        if mode.kind == ModeKind.SETPOINT:
            v.setpoint = None
            if v.armed and not v.landed:
                v.set_behaviour(Behaviour.HOLD)
            elif v.armed:
                v.set_behaviour(Behaviour.IDLE)
            return
        if mode.kind is not None:
            v.start_kind(mode.kind)

    def tick(self, v: EmulatedVehicle, t_s: float) -> None:
        """GUID_TIMEOUT, GCS failsafe, auto-disarm."""
        if not v.armed:
            return
        sp = v.setpoint
        if (
            v.mode.kind == ModeKind.SETPOINT
            and sp is not None
            and sp.timed
            and v.behaviour == Behaviour.SETPOINT
            and t_s - v.setpoint_t > v.params.get("GUID_TIMEOUT")
        ):
            v.set_behaviour(Behaviour.HOLD)  # "stop": velocity target timed out
        fs = int(v.params.get("FS_GCS_ENABLE"))
        if (
            fs in _FS_GCS_ACTIONS
            and v.gcs_heartbeat_t is not None
            and not v.gcs_lost
            and t_s - v.gcs_heartbeat_t > v.params.get("FS_GCS_TIMEOUT")
        ):
            v.gcs_lost = True
            if v.landed:
                v.failsafe_action(None, "GCS heartbeat lost (landed)")
            else:
                v.failsafe_action(_FS_GCS_ACTIONS[fs], "GCS heartbeat lost")
            return
        if v.landed_since is None or v.behaviour == Behaviour.TAKEOFF:
            return
        landed_for = t_s - v.landed_since
        if v.mode.kind in (ModeKind.LAND, ModeKind.RTL) and v.has_flown:
            if landed_for >= LAND_DISARM_DELAY_S:
                v.disarm(reason="landed")
            return
        delay = v.params.get("DISARM_DELAY")
        if delay > 0 and landed_for >= delay:
            v.disarm(reason="DISARM_DELAY")


__all__ = ["ArduPilotFlavour"]

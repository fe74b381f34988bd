"""The PX4 flavour (v1.14/1.15 behaviour of ``commander``, ``navigator`` and ``mavlink``).

* Modes: ``custom_mode = main << 16 | sub << 24``; boot in AUTO.LOITER (Hold). Modes needing RC
  sticks (MANUAL, ALTCTL, POSCTL, STABILIZED, ACRO) or a mission are refused TEMPORARILY_REJECTED,
  as PX4 refuses a mode whose requirements are not met; so is any mode before the estimator has a
  position (``boot_time_s``).
* OFFBOARD: available while a setpoint arrived within COM_OF_LOSS_T (PX4's ``offboardCheck``);
  switching to or arming in OFFBOARD without that is refused. Armed in OFFBOARD, a gap longer than
  COM_OF_LOSS_T triggers COM_OBL_RC_ACT. Without RC the Position / Altitude / Manual actions fall
  back to Land (PX4's failsafe fallback chain); 3 Return, 4 Land, 5 Hold, 6 Terminate and 7 Disarm
  act as named (Terminate stops the motors like Disarm).
* Setpoints: LOCAL_NED and BODY_NED (heading-rotated offset from the current position), any mode
  (proof of life), acting in OFFBOARD; GLOBAL_INT in the global frames, converted about home.
* Takeoff: NAV_TAKEOFF param7 is AMSL (NaN: MIS_TAKEOFF_ALT above home); AUTO.TAKEOFF, then Hold.
* Auto-disarm: COM_DISARM_LAND after landing, COM_DISARM_PRFLT after arming without takeoff.
* GCS link loss: NAV_DLL_ACT after COM_DL_LOSS_T without a GCS heartbeat (default off).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.emulator import modes
from fcdapf_mav.emulator.flavour import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    Flavour,
)
from fcdapf_mav.emulator.modes import FlightMode, ModeKind
from fcdapf_mav.emulator.params import ParamSpec, px4_specs
from fcdapf_mav.emulator.setpoints import PX4_LOCAL_FRAMES, setpoint_from_message

if TYPE_CHECKING:
    from fcdapf_mav.emulator.codec import mavlink
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle

CAP_PARAM_FLOAT = 2
CAP_COMMAND_INT = 8
CAP_PARAM_ENCODE_BYTEWISE = 16
CAP_SET_POSITION_TARGET_LOCAL_NED = 128
CAP_SET_POSITION_TARGET_GLOBAL_INT = 256
CAP_MAVLINK2 = 8192

_OBL_ACTIONS: dict[int, ModeKind | None] = {
    0: ModeKind.LAND,  # Position: needs RC, falls back to Land
    1: ModeKind.LAND,  # Altitude: idem
    2: ModeKind.LAND,  # Manual: idem
    3: ModeKind.RTL,
    4: ModeKind.LAND,
    5: ModeKind.HOLD,
    6: None,  # Terminate
    7: None,  # Disarm
}
_DLL_ACTIONS: dict[int, ModeKind | None] = {
    1: ModeKind.HOLD,
    2: ModeKind.RTL,
    3: ModeKind.LAND,
    5: None,
    6: None,
}


class Px4Flavour(Flavour):
    """PX4 multicopter."""

    name = "px4"
    autopilot = 12
    bytewise_params = True
    capabilities = (
        CAP_PARAM_FLOAT
        | CAP_COMMAND_INT
        | CAP_PARAM_ENCODE_BYTEWISE
        | CAP_SET_POSITION_TARGET_LOCAL_NED
        | CAP_SET_POSITION_TARGET_GLOBAL_INT
        | CAP_MAVLINK2
    )
    flight_sw_version = (1 << 24) | (14 << 16) | (0 << 8) | 0xFF
    refuse_result = MAV_RESULT_TEMPORARILY_REJECTED
    unknown_request_result = MAV_RESULT_DENIED
    set_mode_ack_command = 176  # PX4 turns SET_MODE into a DO_SET_MODE vehicle command
    allow_unsigned = frozenset({0, 109, 246, 247})  # HEARTBEAT, RADIO_STATUS, ADSB, COLLISION
    boot_mode = modes.PX4_LOITER
    vtol_state = 3  # MAV_VTOL_STATE_MC

    def param_specs(self, sysid: int) -> list[ParamSpec]:
        """PX4's COM_*, NAV_DLL_ACT, BAT1_*, MAV_SYS_ID."""
        return px4_specs(sysid)

    def mode_for(self, kind: ModeKind) -> FlightMode:
        """Hold, AUTO.TAKEOFF, AUTO.LAND, AUTO.RTL, OFFBOARD."""
        return {
            ModeKind.HOLD: modes.PX4_LOITER,
            ModeKind.TAKEOFF: modes.PX4_TAKEOFF,
            ModeKind.LAND: modes.PX4_LAND,
            ModeKind.RTL: modes.PX4_RTL,
            ModeKind.SETPOINT: modes.PX4_OFFBOARD,
        }[kind]

    def mode_from_command(self, base_mode: float, custom: float, sub: float) -> FlightMode | None:
        """DO_SET_MODE: param1 must have MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; param2 main, 3 sub."""
        if not math.isfinite(base_mode) or not int(base_mode) & 1 or not math.isfinite(custom):
            return None
        sub_i = int(sub) if math.isfinite(sub) else 0
        return modes.px4_mode(int(custom), sub_i)

    def mode_from_set_mode(self, base_mode: int, custom_mode: int) -> FlightMode | None:
        """SET_MODE: custom_mode in PX4's packed form."""
        if not base_mode & 1:
            return None
        main, sub = modes.px4_split_custom_mode(custom_mode)
        return modes.px4_mode(main, sub)

    def can_enter(self, v: EmulatedVehicle, mode: FlightMode) -> bool:
        """Runnable modes with a position estimate; OFFBOARD also needs the setpoint stream."""
        if mode.kind is None or not v.position_valid:
            return False
        if mode.kind == ModeKind.SETPOINT:
            return v.offboard_signal_ok()
        return True

    def can_arm(self, v: EmulatedVehicle) -> bool:
        """Not in Land/Return; in OFFBOARD only with a live stream."""
        if not v.mode.armable:
            return False
        if v.mode.kind == ModeKind.SETPOINT:
            return v.offboard_signal_ok()
        return True

    def takeoff(self, v: EmulatedVehicle, param7: float) -> int:
        """AUTO.TAKEOFF to param7 (AMSL) or MIS_TAKEOFF_ALT; accepted also while disarmed."""
        if not v.position_valid:
            return MAV_RESULT_TEMPORARILY_REJECTED
        height = param7 - v.home.alt_m if math.isfinite(param7) else math.nan
        if not math.isfinite(height) or height < 0.1:
            height = v.params.get("MIS_TAKEOFF_ALT")
        v.takeoff_alt_m = height
        v.enter_mode(modes.PX4_TAKEOFF)
        return MAV_RESULT_ACCEPTED

    def on_setpoint(self, v: EmulatedVehicle, msg: mavlink.MAVLink_message) -> None:
        """Any mode: proof of life; the controller uses it in OFFBOARD."""
        sp = setpoint_from_message(msg, PX4_LOCAL_FRAMES, v.pos_ned(), v.heading_rad(), v.origin)
        if sp is None:
            v.counters.setpoints_rejected += 1
            return
        if v.apply_setpoint(sp, msg.coordinate_frame) and v.mode.kind == ModeKind.SETPOINT:
            if v.armed and v.behaviour != Behaviour.SETPOINT:
                v.set_behaviour(Behaviour.SETPOINT)

    def on_mode_entered(self, v: EmulatedVehicle, mode: FlightMode) -> None:
        """Start the mode's controller behaviour."""
        if mode.kind is not None:
            v.start_kind(mode.kind)

    def tick(self, v: EmulatedVehicle, t_s: float) -> None:
        """Offboard loss, takeoff completion, GCS link loss, auto-disarm."""
        if not v.armed:
            return
        kind = v.mode.kind
        if kind == ModeKind.SETPOINT and t_s - v.setpoint_t > v.params.get("COM_OF_LOSS_T"):
            action = int(v.params.get("COM_OBL_RC_ACT"))
            v.failsafe_action(_OBL_ACTIONS.get(action, ModeKind.LAND), "offboard setpoints lost")
            return
        if kind == ModeKind.TAKEOFF and v.behaviour == Behaviour.TAKEOFF and v.behaviour_done:
            # Navigator loiters at the takeoff point: the controller's TAKEOFF already holds it.
            v.mode = modes.PX4_LOITER
        dll = int(v.params.get("NAV_DLL_ACT"))
        if (
            dll in _DLL_ACTIONS
            and v.gcs_heartbeat_t is not None
            and not v.gcs_lost
            and t_s - v.gcs_heartbeat_t > v.params.get("COM_DL_LOSS_T")
        ):
            v.gcs_lost = True
            v.failsafe_action(_DLL_ACTIONS[dll], "GCS link lost")
            return
        if v.landed_since is not None and v.behaviour != Behaviour.TAKEOFF:
            landed_for = t_s - v.landed_since
            if v.has_flown:
                limit = v.params.get("COM_DISARM_LAND")
                if limit > 0 and landed_for >= limit:
                    v.disarm(reason="landed (COM_DISARM_LAND)")
            else:
                limit = v.params.get("COM_DISARM_PRFLT")
                if limit > 0 and t_s - v.arm_t >= limit:
                    v.disarm(reason="no takeoff (COM_DISARM_PRFLT)")


__all__ = ["Px4Flavour"]

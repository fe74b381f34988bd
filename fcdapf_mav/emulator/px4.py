"""The PX4 flavour (v1.14/1.15 behaviour of ``commander``, ``navigator`` and ``mavlink``).

* Modes: ``custom_mode = main << 16 | sub << 24``; boot in AUTO.LOITER (Hold). Every known mode
  is ACCEPTED (measured on PX4 SITL): while disarmed the vehicle switches to it even if it cannot
  fly it (MANUAL, ALTCTL, POSCTL, STABILIZED, ACRO need RC sticks, AUTO.MISSION a mission,
  OFFBOARD a setpoint stream) and arming in such a mode is refused; while armed it stays in its
  current mode when the new one cannot run. Unknown modes: TEMPORARILY_REJECTED.
* OFFBOARD: runs while a setpoint arrived within COM_OF_LOSS_T (PX4's ``offboardCheck``). Armed
  in OFFBOARD, a gap longer than COM_OF_LOSS_T triggers COM_OBL_RC_ACT. Without RC the Position /
  Altitude / Manual actions fall back to Return (measured: AUTO.RTL, system_status CRITICAL);
  3 Return, 4 Land, 5 Hold, 6 Terminate and 7 Disarm act as named (Terminate stops the motors
  like Disarm).
* HEARTBEAT base_mode from the control-mode flags PX4 derives from the mode: MANUAL / ALTCTL /
  POSCTL / STABILIZED manual input + stabilize, ACRO manual input, AUTO.* auto + guided +
  stabilize, OFFBOARD stabilize once a setpoint arrived (nothing before).
* COMMAND_INT only in frame GLOBAL_INT (5); any other frame: COMMAND_UNSUPPORTED_MAV_FRAME.
  REQUEST_DATA_STREAM is ignored; a PARAM_SET of the wrong type for an integer parameter is
  dropped without a reply.
* Setpoints: LOCAL_NED and BODY_NED (heading-rotated offset from the current position), any mode
  (proof of life), acting in OFFBOARD; GLOBAL_INT in the global frames, converted about home.
* Takeoff: NAV_TAKEOFF param7 is AMSL (NaN: MIS_TAKEOFF_ALT above home); AUTO.TAKEOFF, then Hold.
* Auto-disarm: COM_DISARM_LAND after landing (from AUTO.LAND / AUTO.RTL the mode then reads
  Hold, as measured), COM_DISARM_PRFLT after arming without takeoff.
* GCS link loss: NAV_DLL_ACT after COM_DL_LOSS_T without a GCS heartbeat (default off).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from fcdapf_mav.control.api import SP_ACC, SP_POS, SP_VEL, Behaviour
from fcdapf_mav.emulator import modes
from fcdapf_mav.emulator.flavour import (
    MAV_MODE_FLAG_AUTO_ENABLED,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_GUIDED_ENABLED,
    MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_MODE_FLAG_STABILIZE_ENABLED,
    MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
    MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
    MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
    MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
    MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    Flavour,
    gcs_heartbeat_lost,
)
from fcdapf_mav.emulator.modes import FlightMode, ModeKind
from fcdapf_mav.emulator.params import ParamSpec, px4_specs
from fcdapf_mav.emulator.setpoints import PX4_LOCAL_FRAMES, setpoint_from_message

if TYPE_CHECKING:
    from fcdapf_mav.emulator.codec import mavlink
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle


_OBL_ACTIONS: dict[int, ModeKind | None] = {
    0: ModeKind.RTL,  # Position: needs RC, falls back to Return (measured on PX4 SITL)
    1: ModeKind.RTL,  # Altitude: idem
    2: ModeKind.RTL,  # Manual: idem
    3: ModeKind.RTL,
    4: ModeKind.LAND,
    5: ModeKind.HOLD,
    6: None,  # Terminate
    7: None,  # Disarm
}
_MANUAL_STAB = MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
_MODE_FLAGS: dict[str, int] = {
    "MANUAL": _MANUAL_STAB,
    "ALTCTL": _MANUAL_STAB,
    "POSCTL": _MANUAL_STAB,
    "STABILIZED": _MANUAL_STAB,
    "ACRO": MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
}
"""base_mode flags of the non-AUTO, non-OFFBOARD modes (measured on PX4 SITL where flown)."""
_AUTO_FLAGS = (
    MAV_MODE_FLAG_AUTO_ENABLED | MAV_MODE_FLAG_GUIDED_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
)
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
        MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | MAV_PROTOCOL_CAPABILITY_MAVLINK2
    )
    flight_sw_version = (1 << 24) | (14 << 16) | (0 << 8) | 0xFF
    refuse_result = MAV_RESULT_TEMPORARILY_REJECTED
    unknown_request_result = MAV_RESULT_DENIED
    set_mode_ack_command = 176  # PX4 turns SET_MODE into a DO_SET_MODE vehicle command
    allow_unsigned = frozenset({0, 109, 246, 247})  # HEARTBEAT, RADIO_STATUS, ADSB, COLLISION
    boot_mode = modes.PX4_LOITER
    kind_modes = {  # noqa: RUF012 - read only
        ModeKind.HOLD: modes.PX4_LOITER,
        ModeKind.TAKEOFF: modes.PX4_TAKEOFF,
        ModeKind.LAND: modes.PX4_LAND,
        ModeKind.RTL: modes.PX4_RTL,
        ModeKind.SETPOINT: modes.PX4_OFFBOARD,
    }
    """Hold, AUTO.TAKEOFF, AUTO.LAND, AUTO.RTL, OFFBOARD."""
    vtol_state = 3  # MAV_VTOL_STATE_MC
    command_int_frames = frozenset({5})  # MAV_FRAME_GLOBAL_INT
    unstreamable_result = MAV_RESULT_FAILED
    heartbeat_interval_settable = False
    honours_request_data_stream = False
    local_position_before_ready = True
    answers_param_type_mismatch = False
    param_defaults = {"RTL_RETURN_ALT": 30.0, "NAV_ACC_RAD": 2.0}  # noqa: RUF012 - read only

    def param_specs(self, sysid: int) -> list[ParamSpec]:
        """PX4's COM_*, NAV_DLL_ACT, BAT1_*, MAV_SYS_ID."""
        return px4_specs(sysid)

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

    def mode_request(self, v: EmulatedVehicle, mode: FlightMode | None) -> tuple[int, bool]:
        """Known modes are ACCEPTED; disarmed the vehicle switches to any of them, armed only to
        one it can run now (PX4 keeps flying the current mode otherwise)."""
        if mode is None:
            return MAV_RESULT_TEMPORARILY_REJECTED, False
        return MAV_RESULT_ACCEPTED, (not v.armed) or self.can_enter(v, mode)

    def base_mode(self, v: EmulatedVehicle) -> int:
        """Custom mode, control-mode flags of the mode, armed."""
        mode = v.mode
        if mode.kind == ModeKind.SETPOINT:
            flags = MAV_MODE_FLAG_STABILIZE_ENABLED if v.setpoint is not None else 0
        else:
            flags = _MODE_FLAGS.get(mode.name, _AUTO_FLAGS)
        armed = MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0
        return MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | flags | armed

    def target_type_mask(self, v: EmulatedVehicle) -> int | None:
        """Always streamed; the ignore bits say which of position / velocity / acceleration the
        position controller is given: all in any mode but OFFBOARD, else the setpoint's."""
        sp = v.setpoint
        if v.mode.kind != ModeKind.SETPOINT or sp is None or sp.flags & SP_POS:
            return 0
        if sp.flags & SP_VEL:
            return 0x007
        return 0x03F if sp.flags & SP_ACC else 0

    def can_arm(self, v: EmulatedVehicle) -> bool:
        """Not in Land/Return nor a mode the emulator cannot fly; in OFFBOARD only with a live
        stream."""
        if not v.mode.armable or v.mode.kind is None:
            return False
        if v.mode.kind == ModeKind.SETPOINT:
            return v.offboard_signal_ok()
        return True

    def takeoff(self, v: EmulatedVehicle, param7: float) -> int:
        """AUTO.TAKEOFF to param7 (AMSL) or MIS_TAKEOFF_ALT; accepted while disarmed, even
        without a position estimate (measured: the mode switches, arming is what is refused)."""
        if v.armed and not v.position_valid:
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
        if dll in _DLL_ACTIONS and gcs_heartbeat_lost(v, t_s, v.params.get("COM_DL_LOSS_T")):
            v.failsafe_action(_DLL_ACTIONS[dll], "GCS link lost")
            return
        if v.landed_since is not None and v.behaviour != Behaviour.TAKEOFF:
            landed_for = t_s - v.landed_since
            if v.has_flown:
                limit = v.params.get("COM_DISARM_LAND")
                if limit > 0 and landed_for >= limit:
                    v.disarm(reason="landed (COM_DISARM_LAND)")
                    if kind in (ModeKind.LAND, ModeKind.RTL):
                        v.mode = modes.PX4_LOITER  # landing done: PX4 shows Hold, disarmed
            else:
                limit = v.params.get("COM_DISARM_PRFLT")
                if limit > 0 and t_s - v.arm_t >= limit:
                    v.disarm(reason="no takeoff (COM_DISARM_PRFLT)")


__all__ = ["Px4Flavour"]

"""The ArduPilot Copter flavour (4.5 behaviour of ``ArduCopter`` and ``GCS_MAVLink``).

* Modes: heartbeat ``custom_mode`` = Copter mode number; boot in STABILIZE. STABILIZE, ALT_HOLD,
  LOITER, POSHOLD and BRAKE hold position (the emulated RC sticks are centred). On the ground
  and disarmed every mode is ACCEPTED, also those the emulator cannot fly (ACRO, AUTO, CIRCLE,
  ...: measured on Copter SITL), and arming in them is refused; armed, such a mode is refused
  with FAILED. Position modes (GUIDED, LOITER, RTL, POSHOLD, BRAKE) and arming need the
  estimator (``boot_time_s``). Arming in AUTO, RTL, LAND or SMART_RTL is refused.
* base_mode: custom mode, manual input and stabilize always, guided unless the mode has a
  manual throttle (STABILIZE, ACRO, DRIFT), armed.
* Streams: nothing but HEARTBEAT (and a TIMESYNC every 10 s) until a client asks with
  SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM; LOCAL_POSITION_NED only once the EKF has an
  origin (``boot_time_s``); POSITION_TARGET_LOCAL_NED only in GUIDED.
* GUIDED: NAV_TAKEOFF (param7 = metres above home) needs GUIDED, armed and landed, else FAILED.
  Setpoints act only in GUIDED and only once flying; frames LOCAL_NED (from the EKF origin),
  LOCAL_OFFSET_NED (from the current position), BODY_NED (heading-rotated, from the origin) and
  BODY_OFFSET_NED (heading-rotated, from the current position), plus GLOBAL_INT. Position targets
  persist; velocity/acceleration targets stop (brake to zero velocity) after GUID_TIMEOUT
  without an update.
* Disarm: LAND / RTL disarm 1 s after touchdown (motor spool-down); otherwise DISARM_DELAY
  seconds on the ground (0: off). GCS failsafe: FS_GCS_ENABLE after FS_GCS_TIMEOUT without a
  heartbeat from MAV_GCS_SYSID (1, 3, 4: RTL; 5: LAND; landed: disarm).
* SET_MODE is acknowledged with COMMAND_ACK(command = 11), as ArduPilot does.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from fcdapf_mav.control.api import SP_ACC, SP_POS, SP_VEL, Behaviour
from fcdapf_mav.emulator import modes
from fcdapf_mav.emulator.flavour import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_GUIDED_ENABLED,
    MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_MODE_FLAG_STABILIZE_ENABLED,
    MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
    MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
    MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
    MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    Flavour,
    gcs_heartbeat_lost,
)
from fcdapf_mav.emulator.modes import FlightMode, ModeKind
from fcdapf_mav.emulator.params import ParamSpec, ardupilot_specs
from fcdapf_mav.emulator.setpoints import ARDUPILOT_LOCAL_FRAMES, setpoint_from_message

if TYPE_CHECKING:
    from fcdapf_mav.emulator.codec import mavlink
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle


LAND_DISARM_DELAY_S = 1.0
"""LAND / RTL disarm this long after touchdown (ArduCopter waits for the motors to spool down)."""

_MANUAL_THROTTLE = frozenset({"STABILIZE", "ACRO", "DRIFT"})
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
    capabilities = (  # Copter reports PARAM_FLOAT and no PARAM_ENCODE bit (measured, 4.7)
        MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | MAV_PROTOCOL_CAPABILITY_MAVLINK2
    )
    flight_sw_version = (4 << 24) | (5 << 16) | (0 << 8) | 0xFF
    refuse_result = MAV_RESULT_FAILED
    unknown_request_result = MAV_RESULT_FAILED
    set_mode_ack_command = 11
    allow_unsigned = frozenset({109})  # RADIO_STATUS
    boot_mode = modes.AP_STABILIZE
    kind_modes = {  # noqa: RUF012 - read only
        ModeKind.HOLD: modes.AP_LOITER,
        ModeKind.TAKEOFF: modes.AP_GUIDED,
        ModeKind.LAND: modes.AP_LAND,
        ModeKind.RTL: modes.AP_RTL,
        ModeKind.SETPOINT: modes.AP_GUIDED,
    }
    """LOITER, GUIDED (takeoff stays in GUIDED), LAND, RTL, GUIDED."""
    vtol_state = 0
    command_int_frames = None
    unstreamable_result = MAV_RESULT_DENIED
    heartbeat_interval_settable = True
    honours_request_data_stream = True
    local_position_before_ready = False
    answers_param_type_mismatch = True
    param_defaults: dict[str, float] = {}  # noqa: RUF012 - read only

    def param_specs(self, sysid: int) -> list[ParamSpec]:
        """GUID_TIMEOUT, DISARM_DELAY, FS_GCS_*, MAV_GCS_SYSID, BATT_CAPACITY, MAV_SYSID."""
        return ardupilot_specs(sysid)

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

    def mode_request(self, v: EmulatedVehicle, mode: FlightMode | None) -> tuple[int, bool]:
        """Disarmed: any mode but a position mode before the EKF is ready; armed: the modes
        the emulator can fly. Refusals are FAILED."""
        if mode is None:
            return MAV_RESULT_FAILED, False
        ok = (not v.armed and (v.position_valid or mode.name not in _POSITION_MODES)) or (
            self.can_enter(v, mode)
        )
        return (MAV_RESULT_ACCEPTED, True) if ok else (MAV_RESULT_FAILED, False)

    def base_mode(self, v: EmulatedVehicle) -> int:
        """Custom mode + manual input + stabilize, guided unless manual throttle, armed."""
        flags = (
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            | MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        if v.mode.name not in _MANUAL_THROTTLE:
            flags |= MAV_MODE_FLAG_GUIDED_ENABLED
        return flags | (MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)

    def target_type_mask(self, v: EmulatedVehicle) -> int | None:
        """GUIDED only, by submode: position (also takeoff and hold) 0x0DF8, velocity 0x0C07,
        position + velocity 0x0C00, acceleration 0x0C3F (yaw bits always set)."""
        if v.mode.kind != ModeKind.SETPOINT:
            return None
        sp = v.setpoint
        if sp is None or v.behaviour != Behaviour.SETPOINT:
            return 0x0DF8
        if sp.flags & SP_POS:
            return 0x0C00 if sp.flags & SP_VEL else 0x0DF8
        if sp.flags & SP_VEL:
            return 0x0C07
        return 0x0C3F if sp.flags & SP_ACC else 0x0DF8

    def arm_refusal_text(self, v: EmulatedVehicle) -> str | None:
        """Copter says why (severity CRITICAL), as its arming checks do."""
        if not v.position_valid:
            return "Arm: Need Position Estimate"
        if not self.can_arm(v):
            return "Arm: Mode not armable"
        return "PreArm: Check failed"

    def can_arm(self, v: EmulatedVehicle) -> bool:
        """Not in AUTO / RTL / LAND / SMART_RTL nor a mode the emulator cannot fly."""
        return v.mode.armable and v.mode.kind is not None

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
            and not v.target_stopped
            and v.behaviour == Behaviour.SETPOINT
            and t_s - v.setpoint_t > v.params.get("GUID_TIMEOUT")
        ):
            # "stop": brake to zero velocity and stay where that ends (no return to the point
            # where the timeout hit)
            v.fleet.set_setpoint(0, SP_VEL, vel_ned=np.zeros(3))
            v.target_stopped = True
        fs = int(v.params.get("FS_GCS_ENABLE"))
        if fs in _FS_GCS_ACTIONS and gcs_heartbeat_lost(v, t_s, v.params.get("FS_GCS_TIMEOUT")):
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

"""The contract of an autopilot flavour: what differs between PX4 and ArduPilot on the wire.

``EmulatedVehicle`` (vehicle.py) owns everything both autopilots do alike (arming rules, commands,
parameters, telemetry, signing); a ``Flavour`` answers the questions where they differ. A new
autopilot is a new file implementing this class, not a new ``if`` in the vehicle.

The MAV_RESULT, MAV_MODE_FLAG and MAV_PROTOCOL_CAPABILITY numbers below are written by hand on
purpose, not imported from pymavlink: the emulator is an independent implementation that the
ground station is tested against (see ``codec.py``);
``tests/emulator/test_tables_match_pymavlink.py`` checks them against pymavlink.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING

from fcdapf_mav.emulator.modes import FlightMode, ModeKind
from fcdapf_mav.emulator.params import ParamSpec

if TYPE_CHECKING:
    from fcdapf_mav.emulator.codec import mavlink
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME = 9

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_AUTO_ENABLED = 4
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128

MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT = 2
MAV_PROTOCOL_CAPABILITY_COMMAND_INT = 8
MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE = 16
MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED = 128
MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT = 256
MAV_PROTOCOL_CAPABILITY_MAVLINK2 = 8192


def gcs_heartbeat_lost(v: EmulatedVehicle, t_s: float, timeout_s: float) -> bool:
    """Whether ``v``'s ground station has just gone silent: a GCS heartbeat was heard once and
    none for more than ``timeout_s`` (vehicle time). Marks the loss, so that each autopilot's
    link-loss failsafe (ArduPilot FS_GCS_*, PX4 NAV_DLL_ACT) acts once per silence."""
    if v.gcs_heartbeat_t is None or v.gcs_lost or t_s - v.gcs_heartbeat_t <= timeout_s:
        return False
    v.gcs_lost = True
    return True


class Flavour(ABC):
    """Autopilot-specific behaviour. Attributes are wire constants; methods are policies."""

    name: str
    """``px4`` or ``ardupilot`` (also the telemetry-rate table to use)."""
    autopilot: int
    """HEARTBEAT.autopilot: MAV_AUTOPILOT_PX4 (12) or MAV_AUTOPILOT_ARDUPILOTMEGA (3)."""
    bytewise_params: bool
    """PX4 packs integer parameters bytewise; ArduPilot casts."""
    capabilities: int
    """AUTOPILOT_VERSION.capabilities: only what the emulator really implements."""
    flight_sw_version: int
    """AUTOPILOT_VERSION.flight_sw_version (major << 24 | minor << 16 | patch << 8 | type)."""
    refuse_result: int
    """COMMAND_ACK result of a refused arm, disarm or mode change."""
    unknown_request_result: int
    """COMMAND_ACK result of REQUEST_MESSAGE for a message the vehicle cannot send."""
    set_mode_ack_command: int | None
    """COMMAND_ACK.command answering a SET_MODE message (None: no ack)."""
    allow_unsigned: frozenset[int]
    """Message ids accepted unsigned while signing is on."""
    boot_mode: FlightMode
    kind_modes: Mapping[ModeKind, FlightMode]
    """The mode a command or failsafe switches to for each kind (e.g. HOLD -> Hold/LOITER)."""
    vtol_state: int
    """EXTENDED_SYS_STATE.vtol_state (PX4 reports MC, ArduPilot UNDEFINED)."""
    command_int_frames: frozenset[int] | None
    """COMMAND_INT frames accepted (others: COMMAND_UNSUPPORTED_MAV_FRAME); None = any."""
    unstreamable_result: int
    """SET_MESSAGE_INTERVAL result for a message the vehicle cannot stream."""
    heartbeat_interval_settable: bool
    """Whether SET_MESSAGE_INTERVAL may change the HEARTBEAT rate (else FAILED)."""
    honours_request_data_stream: bool
    """Whether REQUEST_DATA_STREAM (ArduPilot's stream groups) changes any rate."""
    answers_param_type_mismatch: bool
    """Whether a PARAM_SET of the wrong type for an integer parameter still gets a PARAM_VALUE."""
    param_defaults: dict[str, float]
    """Defaults of controller parameters that differ from ``ControlParams`` in this autopilot."""
    local_position_before_ready: bool
    """Whether LOCAL_POSITION_NED is sent before the estimator is ready (ArduPilot waits for
    its EKF origin)."""

    @abstractmethod
    def param_specs(self, sysid: int) -> list[ParamSpec]:
        """The emulator-owned parameters of this flavour."""

    def mode_for(self, kind: ModeKind) -> FlightMode:
        """The mode a command or failsafe switches to for ``kind`` (from ``kind_modes``)."""
        return self.kind_modes[kind]

    @abstractmethod
    def mode_from_command(self, base_mode: float, custom: float, sub: float) -> FlightMode | None:
        """The mode DO_SET_MODE (param1..3) asks for; None if it names no mode."""

    @abstractmethod
    def mode_from_set_mode(self, base_mode: int, custom_mode: int) -> FlightMode | None:
        """The mode a SET_MODE message asks for; None if it names no mode."""

    @abstractmethod
    def can_enter(self, v: EmulatedVehicle, mode: FlightMode) -> bool:
        """Whether ``v`` may switch to ``mode`` now (a kind-None mode never can)."""

    @abstractmethod
    def mode_request(self, v: EmulatedVehicle, mode: FlightMode | None) -> tuple[int, bool]:
        """A client asks for ``mode`` (None: names no mode): (COMMAND_ACK result, whether the
        vehicle switches to it)."""

    @abstractmethod
    def base_mode(self, v: EmulatedVehicle) -> int:
        """HEARTBEAT.base_mode (MAV_MODE_FLAG bits) in the current mode and arming state."""

    @abstractmethod
    def target_type_mask(self, v: EmulatedVehicle) -> int | None:
        """POSITION_TARGET_LOCAL_NED.type_mask of the target in force (None: not sent)."""

    def arm_refusal_text(self, v: EmulatedVehicle) -> str | None:
        """STATUSTEXT the autopilot sends when it refuses to arm (None: none)."""
        return None

    @abstractmethod
    def can_arm(self, v: EmulatedVehicle) -> bool:
        """Mode-specific arming condition (pre-arm health is checked by the vehicle)."""

    @abstractmethod
    def takeoff(self, v: EmulatedVehicle, param7: float) -> int:
        """Handle MAV_CMD_NAV_TAKEOFF (``param7`` altitude as the flavour reads it); result."""

    @abstractmethod
    def on_setpoint(self, v: EmulatedVehicle, msg: mavlink.MAVLink_message) -> None:
        """Handle SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT (already target-filtered)."""

    @abstractmethod
    def on_mode_entered(self, v: EmulatedVehicle, mode: FlightMode) -> None:
        """Start the behaviour of ``mode`` (also called after arming)."""

    @abstractmethod
    def tick(self, v: EmulatedVehicle, t_s: float) -> None:
        """Periodic checks (setpoint timeouts, failsafes, takeoff completion, auto-disarm)."""


__all__ = [
    "MAV_MODE_FLAG_AUTO_ENABLED",
    "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_GUIDED_ENABLED",
    "MAV_MODE_FLAG_MANUAL_INPUT_ENABLED",
    "MAV_MODE_FLAG_SAFETY_ARMED",
    "MAV_MODE_FLAG_STABILIZE_ENABLED",
    "MAV_PROTOCOL_CAPABILITY_COMMAND_INT",
    "MAV_PROTOCOL_CAPABILITY_MAVLINK2",
    "MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE",
    "MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT",
    "MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT",
    "MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED",
    "MAV_RESULT_ACCEPTED",
    "MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME",
    "MAV_RESULT_DENIED",
    "MAV_RESULT_FAILED",
    "MAV_RESULT_TEMPORARILY_REJECTED",
    "MAV_RESULT_UNSUPPORTED",
    "Flavour",
    "gcs_heartbeat_lost",
]

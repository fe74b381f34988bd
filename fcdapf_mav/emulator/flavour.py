"""The contract of an autopilot flavour: what differs between PX4 and ArduPilot on the wire.

``EmulatedVehicle`` (vehicle.py) owns everything both autopilots do alike (arming rules, commands,
parameters, telemetry, signing); a ``Flavour`` answers the questions where they differ. A new
autopilot is a new file implementing this class, not a new ``if`` in the vehicle.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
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
    vtol_state: int
    """EXTENDED_SYS_STATE.vtol_state (PX4 reports MC, ArduPilot UNDEFINED)."""

    @abstractmethod
    def param_specs(self, sysid: int) -> list[ParamSpec]:
        """The emulator-owned parameters of this flavour."""

    @abstractmethod
    def mode_for(self, kind: ModeKind) -> FlightMode:
        """The mode a command or failsafe switches to for ``kind`` (e.g. HOLD -> Hold/LOITER)."""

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
    "MAV_RESULT_ACCEPTED",
    "MAV_RESULT_DENIED",
    "MAV_RESULT_FAILED",
    "MAV_RESULT_TEMPORARILY_REJECTED",
    "MAV_RESULT_UNSUPPORTED",
    "Flavour",
]

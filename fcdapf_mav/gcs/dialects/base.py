"""The :class:`Dialect` contract and the registry of known autopilots."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from fcdapf_mav.gcs.telemetry import VehicleState


@dataclass(frozen=True)
class ModeRequest:
    """MAV_CMD_DO_SET_MODE parameters and the heartbeat custom_mode that confirms the mode."""

    name: str
    base_mode: int
    custom_main: float
    custom_sub: float
    expect_custom_mode: int


class Dialect(Protocol):
    """What the pymavlink link needs to know about an autopilot."""

    name: str
    autopilot: int
    """HEARTBEAT ``autopilot`` value (MAV_AUTOPILOT)."""
    offboard: ModeRequest
    """The mode that follows SET_POSITION_TARGET_LOCAL_NED (OFFBOARD / GUIDED)."""
    hold: ModeRequest
    """Hover in place, not following setpoints."""
    guided_before_arming: bool
    """True if the vehicle must be in the offboard mode before arming and takeoff (ArduPilot)."""
    takeoff_altitude_param: str
    """Parameter to set to the takeoff altitude before NAV_TAKEOFF ('' = use param7)."""
    extra_telemetry_hz: dict[str, float]
    """Messages this autopilot must be asked for beyond the mission's ``telemetry_hz`` (Hz)."""
    armable_messages: tuple[str, ...]
    """Messages :meth:`armable_reason` reads (named when one never arrives)."""
    data_stream_of: dict[str, int]
    """Message name -> REQUEST_DATA_STREAM group that carries it (the fallback)."""

    def armable_reason(self, s: VehicleState) -> str:
        """'' if the vehicle reports it can arm, else what it still lacks."""
        ...

    def takeoff_params(self, alt_m: float, s: VehicleState) -> tuple[float, ...]:
        """The 7 params of MAV_CMD_NAV_TAKEOFF to climb to ``alt_m`` above home."""
        ...

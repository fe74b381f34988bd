"""Flight-mode tables of the two autopilot flavours and what each mode does in the emulator.

PX4: ``custom_mode = main << 16 | sub << 24`` (``commander/px4_custom_mode.h``). ArduPilot Copter:
``custom_mode`` is the mode number (``ArduCopter/mode.h``). Each mode maps to a ``ModeKind``, the
controller behaviour that runs it; modes whose kind is ``None`` cannot run here (they need RC
sticks or a mission) and are refused as the real autopilot refuses a mode it cannot enter.

These tables are the emulator's own on purpose, taken from the autopilots' sources rather than
from pymavlink, so that the ground station's pymavlink mode handling is tested against an
independent implementation (see ``codec.py``); ``tests/emulator/test_tables_match_pymavlink.py``
checks them against pymavlink's ``COPTER_MODE`` enum and ``mavutil.px4_map``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class ModeKind(Enum):
    """What a flight mode makes the vehicle do (maps onto ``control.api.Behaviour``)."""

    HOLD = "hold"
    """Hold position (PX4 Hold, ArduPilot LOITER / POSHOLD / BRAKE and stick modes, sticks
    centred)."""
    SETPOINT = "setpoint"
    """Track external setpoints (PX4 OFFBOARD, ArduPilot GUIDED)."""
    TAKEOFF = "takeoff"
    """Climb to the takeoff altitude, then Hold (PX4 AUTO.TAKEOFF)."""
    LAND = "land"
    """Descend and land where the vehicle is."""
    RTL = "rtl"
    """Return to home and land."""


@dataclass(frozen=True)
class FlightMode:
    """One autopilot mode: its name (as clients print it), wire value and emulator behaviour."""

    name: str
    custom_mode: int
    kind: ModeKind | None
    """``None``: the mode exists on the real autopilot but cannot run in the emulator."""
    armable: bool = True
    """Whether the autopilot allows arming in this mode."""


# --- PX4 -----------------------------------------------------------------------------------------
PX4_MAIN_MANUAL = 1
PX4_MAIN_ALTCTL = 2
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_ACRO = 5
PX4_MAIN_OFFBOARD = 6
PX4_MAIN_STABILIZED = 7
PX4_SUB_READY = 1
PX4_SUB_TAKEOFF = 2
PX4_SUB_LOITER = 3
PX4_SUB_MISSION = 4
PX4_SUB_RTL = 5
PX4_SUB_LAND = 6


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's heartbeat ``custom_mode`` for main mode ``main`` and AUTO sub mode ``sub``."""
    return (main & 0xFF) << 16 | (sub & 0xFF) << 24


def px4_split_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 ``custom_mode``."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def _px4(name: str, main: int, sub: int, kind: ModeKind | None, armable: bool = True) -> FlightMode:
    return FlightMode(name, px4_custom_mode(main, sub), kind, armable)


PX4_MANUAL = _px4("MANUAL", PX4_MAIN_MANUAL, 0, None)
PX4_ALTCTL = _px4("ALTCTL", PX4_MAIN_ALTCTL, 0, None)
PX4_POSCTL = _px4("POSCTL", PX4_MAIN_POSCTL, 0, None)
PX4_ACRO = _px4("ACRO", PX4_MAIN_ACRO, 0, None)
PX4_STABILIZED = _px4("STABILIZED", PX4_MAIN_STABILIZED, 0, None)
PX4_OFFBOARD = _px4("OFFBOARD", PX4_MAIN_OFFBOARD, 0, ModeKind.SETPOINT)
PX4_TAKEOFF = _px4("AUTO.TAKEOFF", PX4_MAIN_AUTO, PX4_SUB_TAKEOFF, ModeKind.TAKEOFF)
PX4_LOITER = _px4("AUTO.LOITER", PX4_MAIN_AUTO, PX4_SUB_LOITER, ModeKind.HOLD)
PX4_MISSION = _px4("AUTO.MISSION", PX4_MAIN_AUTO, PX4_SUB_MISSION, None)
PX4_RTL = _px4("AUTO.RTL", PX4_MAIN_AUTO, PX4_SUB_RTL, ModeKind.RTL, armable=False)
PX4_LAND = _px4("AUTO.LAND", PX4_MAIN_AUTO, PX4_SUB_LAND, ModeKind.LAND, armable=False)

PX4_MODES: dict[int, FlightMode] = {
    m.custom_mode: m
    for m in (
        PX4_MANUAL,
        PX4_ALTCTL,
        PX4_POSCTL,
        PX4_ACRO,
        PX4_STABILIZED,
        PX4_OFFBOARD,
        PX4_TAKEOFF,
        PX4_LOITER,
        PX4_MISSION,
        PX4_RTL,
        PX4_LAND,
    )
}
"""Every PX4 multicopter mode a client can ask for, by ``custom_mode``."""


def px4_mode(main: int, sub: int) -> FlightMode | None:
    """The PX4 mode for DO_SET_MODE ``param2 = main``, ``param3 = sub`` (None if no such mode).

    AUTO without a sub mode means AUTO.MISSION, as in PX4's commander.
    """
    if main == PX4_MAIN_AUTO and sub == 0:
        sub = PX4_SUB_MISSION
    if main != PX4_MAIN_AUTO:
        sub = 0
    return PX4_MODES.get(px4_custom_mode(main, sub))


# --- ArduPilot Copter ----------------------------------------------------------------------------
def _ap(name: str, number: int, kind: ModeKind | None, armable: bool = True) -> FlightMode:
    return FlightMode(name, number, kind, armable)


AP_STABILIZE = _ap("STABILIZE", 0, ModeKind.HOLD)
AP_ACRO = _ap("ACRO", 1, None)
AP_ALT_HOLD = _ap("ALT_HOLD", 2, ModeKind.HOLD)
AP_AUTO = _ap("AUTO", 3, None, armable=False)
AP_GUIDED = _ap("GUIDED", 4, ModeKind.SETPOINT)
AP_LOITER = _ap("LOITER", 5, ModeKind.HOLD)
AP_RTL = _ap("RTL", 6, ModeKind.RTL, armable=False)
AP_CIRCLE = _ap("CIRCLE", 7, None)
AP_LAND = _ap("LAND", 9, ModeKind.LAND, armable=False)
AP_DRIFT = _ap("DRIFT", 11, None)
AP_SPORT = _ap("SPORT", 13, None)
AP_FLIP = _ap("FLIP", 14, None)
AP_AUTOTUNE = _ap("AUTOTUNE", 15, None)
AP_POSHOLD = _ap("POSHOLD", 16, ModeKind.HOLD)
AP_BRAKE = _ap("BRAKE", 17, ModeKind.HOLD)
AP_THROW = _ap("THROW", 18, None)
AP_GUIDED_NOGPS = _ap("GUIDED_NOGPS", 20, None)
AP_SMART_RTL = _ap("SMART_RTL", 21, ModeKind.RTL, armable=False)

AP_MODES: dict[int, FlightMode] = {
    m.custom_mode: m
    for m in (
        AP_STABILIZE,
        AP_ACRO,
        AP_ALT_HOLD,
        AP_AUTO,
        AP_GUIDED,
        AP_LOITER,
        AP_RTL,
        AP_CIRCLE,
        AP_LAND,
        AP_DRIFT,
        AP_SPORT,
        AP_FLIP,
        AP_AUTOTUNE,
        AP_POSHOLD,
        AP_BRAKE,
        AP_THROW,
        AP_GUIDED_NOGPS,
        AP_SMART_RTL,
    )
}
"""ArduPilot Copter modes by number."""


__all__ = [
    "AP_MODES",
    "PX4_MODES",
    "FlightMode",
    "ModeKind",
    "px4_custom_mode",
    "px4_mode",
    "px4_split_custom_mode",
]

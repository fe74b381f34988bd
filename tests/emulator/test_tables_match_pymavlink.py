"""The emulator's own protocol numbers (written by hand on purpose, so that the emulator is an
implementation independent of the ground station's pymavlink) agree with pymavlink's.

Every module-level constant of the emulator named after a MAVLink enum entry, and every flight
mode of its mode tables, is looked up in pymavlink (``ardupilotmega`` dialect, PX4 custom modes
from ``mavutil``); a constant added to these modules under one of these prefixes is checked
without touching this file.
"""

from __future__ import annotations

from types import ModuleType

import pytest
from pymavlink import mavutil

from fcdapf_mav.emulator import commands, flavour, modes, setpoints, snapshot, telemetry, traffic
from fcdapf_mav.emulator.codec import mavlink

_SENSOR_NAMES = {"GYRO": "SENSOR_3D_GYRO", "ACCEL": "SENSOR_3D_ACCEL", "MAG": "SENSOR_3D_MAG"}
_SENSOR_NAMES |= {"ABS_PRESSURE": "SENSOR_ABSOLUTE_PRESSURE"}
_SENSOR_NAMES |= {"AHRS": "AHRS", "PREARM_CHECK": "PREARM_CHECK"}

_NEWER_THAN_PYMAVLINK = {"MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME": 9}
"""Entries of the current ``common.xml`` missing from pymavlink (2.4.50 lacks them); once
it has them, its value is the one checked."""

# (module, prefix of its constants, pymavlink name of the rest)
_RULES: list[tuple[ModuleType, str, object]] = [
    (flavour, "MAV_", lambda rest: f"MAV_{rest}"),
    (snapshot, "MAV_STATE_", lambda rest: f"MAV_STATE_{rest}"),
    (snapshot, "LANDED_", lambda rest: f"MAV_LANDED_STATE_{rest}"),
    (commands, "CMD_", lambda rest: f"MAV_CMD_{rest}"),
    (setpoints, "FRAME_", lambda rest: f"MAV_FRAME_{rest}"),
    (
        telemetry,
        "SENSOR_",
        lambda rest: f"MAV_SYS_STATUS_{_SENSOR_NAMES.get(rest, 'SENSOR_' + rest)}",
    ),
    (traffic, "ADSB_", lambda rest: f"ADSB_{rest}"),
    (modes, "PX4_MAIN_", lambda rest: f"PX4_CUSTOM_MAIN_MODE_{rest}"),
    (modes, "PX4_SUB_", lambda rest: f"PX4_CUSTOM_SUB_MODE_AUTO_{rest}"),
]


def _pairs(module: ModuleType, prefix: str, theirs: object) -> list:
    short = module.__name__.rsplit(".", 1)[-1]
    out = []
    for name, value in vars(module).items():
        if name.startswith(prefix) and isinstance(value, int) and not isinstance(value, bool):
            their_name = theirs(name.removeprefix(prefix))  # type: ignore[operator]
            out.append(pytest.param(value, their_name, id=f"{short}.{name}"))
    return out


PAIRS = [p for rule in _RULES for p in _pairs(*rule)]


@pytest.mark.parametrize("rule", _RULES, ids=lambda r: f"{r[0].__name__}:{r[1]}")
def test_every_rule_finds_constants(rule):
    assert _pairs(*rule)


@pytest.mark.parametrize(("ours", "their_name"), PAIRS)
def test_constant_matches_pymavlink(ours: int, their_name: str):
    source = mavutil if their_name.startswith("PX4_CUSTOM_") else mavlink
    theirs = getattr(source, their_name, _NEWER_THAN_PYMAVLINK.get(their_name))
    assert theirs is not None, f"pymavlink has no {their_name}"
    assert ours == theirs


@pytest.mark.parametrize("mode", modes.AP_MODES.values(), ids=lambda m: m.name)
def test_ardupilot_copter_mode_numbers(mode: modes.FlightMode):
    assert mode.custom_mode == getattr(mavlink, f"COPTER_MODE_{mode.name}")
    assert mavutil.mode_mapping_acm[mode.custom_mode] == mode.name


@pytest.mark.parametrize("mode", modes.PX4_MODES.values(), ids=lambda m: m.name)
def test_px4_custom_modes(mode: modes.FlightMode):
    _, main, sub = mavutil.px4_map[mode.name.removeprefix("AUTO.")]
    assert mode.custom_mode == modes.px4_custom_mode(main, sub)

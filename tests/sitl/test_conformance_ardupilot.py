"""Differential conformance, ArduPilot: the same scripted client against the emulator's
ArduPilot flavour (always) and real ArduPilot Copter SITL, raw, SERIAL0 as UDP client (marker
``sitl``). See tests/sitl/conformance.py."""

from __future__ import annotations

from typing import Any, ClassVar

from . import sequences_ardupilot
from .conformance import ConformanceSuite, Session

HOME = (47.397742, 8.545594, 488.0)
SPEEDUP = 10.0
"""ArduPilot's --speedup is achieved exactly (10.0 on this machine kind)."""


class TestArduPilot(ConformanceSuite):
    autopilot = "ardupilot"
    label = "ArduPilot"
    home = HOME
    real_speedup = SPEEDUP
    emulator: ClassVar[dict[str, Any]] = {
        "speedup": SPEEDUP,
        "home": list(HOME),
        # Copter refuses to arm in GUIDED until its EKF has a position, about 42 s of vehicle
        # time after boot in SITL (timing only: a parameter of the emulator)
        "boot_time_s": 40.0,
    }
    sessions = (Session("flight", sequences_ardupilot.run_all),)
    sequences = 10

"""Differential conformance, PX4: the same scripted client against the emulator's PX4 flavour
(always) and real PX4 SITL with SIH (marker ``sitl``). See tests/sitl/conformance.py."""

from __future__ import annotations

from typing import Any, ClassVar

from . import sequences_px4
from .conformance import ConformanceSuite, Session

HOME = (47.397742, 8.545594, 488.0)
SPEED_FACTOR = 11.5
"""Asked of PX4 SIH; it achieves about 10 on this machine kind (tests/sitl/README in shared)."""


class TestPx4(ConformanceSuite):
    autopilot = "px4"
    label = "PX4"
    home = HOME
    real_speedup = SPEED_FACTOR
    emulator: ClassVar[dict[str, Any]] = {
        "speedup": 10.0,
        "home": list(HOME),
        # start_px4.sh's rcS multiplies these link-loss timeouts by the speed factor
        "params": {"COM_OF_LOSS_T": 1.0 * SPEED_FACTOR, "COM_DL_LOSS_T": 10.0 * SPEED_FACTOR},
    }
    sessions = (
        Session("flight", sequences_px4.run_all),
        Session(
            "no_gps",
            sequences_px4.run_not_ready,
            emulator_config={"boot_time_s": 600.0},  # never ready, as PX4 without a GPS
            real_env={"PX4_PARAM_SENS_EN_GPSSIM": "0"},
        ),
    )
    sequences = 13

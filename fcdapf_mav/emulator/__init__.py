"""Built-in MAVLink vehicle emulator (``fcdapf-sitl``): the 12-state model behind PX4- and
ArduPilot-like MAVLink 2 links. See docs/emulator.md.

Public API: ``Emulator`` and ``EmulatorConfig`` (in-process), ``emulated_vehicles`` (context
manager for tests), the pytest plugin ``fcdapf_mav.emulator.pytest_plugin`` and the CLI
``fcdapf_mav.emulator.cli:main``.
"""

from fcdapf_mav.emulator.config import EmulatorConfig, LinkSpec
from fcdapf_mav.emulator.emulator import Emulator
from fcdapf_mav.emulator.errors import (
    EmulatorConfigError,
    EmulatorError,
    EmulatorIOError,
    EmulatorStateError,
)
from fcdapf_mav.emulator.harness import EmulatedVehicles, emulated_vehicles
from fcdapf_mav.emulator.status import EmulatorStats, VehicleStatus
from fcdapf_mav.geo import GeoPoint

__all__ = [
    "EmulatedVehicles",
    "Emulator",
    "EmulatorConfig",
    "EmulatorConfigError",
    "EmulatorError",
    "EmulatorIOError",
    "EmulatorStateError",
    "EmulatorStats",
    "GeoPoint",
    "LinkSpec",
    "VehicleStatus",
    "emulated_vehicles",
]

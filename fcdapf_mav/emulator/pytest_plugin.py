"""pytest plugin: the ``emulated_vehicles`` fixture (a factory) for testing MAVLink programs.

Enable it with ``pytest_plugins = ["fcdapf_mav.emulator.pytest_plugin"]`` in a conftest.py (or
through the package's ``pytest11`` entry point). Each call starts an emulator on free ports; all of
them stop when the test ends::

    def test_arm(emulated_vehicles):
        fleet = emulated_vehicles(n=3, speedup=20, autopilot="px4")
        conn = mavutil.mavlink_connection(fleet.connection_strings[0])
        ...
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import ExitStack
from typing import Any

import pytest

from fcdapf_mav.emulator.harness import EmulatedVehicles
from fcdapf_mav.emulator.harness import emulated_vehicles as _emulated_vehicles

EmulatedVehiclesFactory = Callable[..., EmulatedVehicles]


@pytest.fixture
def emulated_vehicles() -> Iterator[EmulatedVehiclesFactory]:
    """Factory ``(n=1, speedup=10.0, autopilot="px4", **config) -> EmulatedVehicles``."""
    with ExitStack() as stack:

        def start(
            n: int = 1, speedup: float = 10.0, autopilot: str = "px4", **config: Any
        ) -> EmulatedVehicles:
            return stack.enter_context(_emulated_vehicles(n, speedup, autopilot, **config))

        yield start

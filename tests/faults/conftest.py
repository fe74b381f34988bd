"""Fixtures of the fault tests: the rig of :mod:`.rig` with the emulator of the pytest plugin."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from fcdapf_mav.emulator.harness import free_udp_ports

from .rig import MISSIONS, Rig, close_rig, make_rig, mission_behind_relay, wait_for

__all__ = ["MISSIONS", "free_udp_ports", "mission_behind_relay", "wait_for"]


@pytest.fixture
def rig(emulated_vehicles: Any, tmp_path: Path) -> Iterator[Callable[..., Rig]]:
    """Factory ``(speedup=SPEEDUP, emulator=dict(...), **mission_changes) -> Rig`` (not started)."""
    made: list[Rig] = []

    def make(**kw: Any) -> Rig:
        r = make_rig(emulated_vehicles, tmp_path, **kw)
        made.append(r)
        return r

    yield make
    for r in made:
        close_rig(r)

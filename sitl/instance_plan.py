"""The contract between an autopilot's launch recipe and the supervisor that runs it.

A recipe (``px4_build.py``, ``ardupilot_cmd.py``) turns a mission and the user's checkout into a
:class:`LaunchPlan`: for each instance the exact command, environment, working dir, the UDP
port where its HEARTBEAT must arrive (the mission's port) and every port it will bind. The
supervisor (``supervisor.py``) checks the ports, starts, waits, reports and stops; it knows
nothing about PX4 or ArduPilot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from port_check import PortNeed
from start_positions import Start


class LaunchError(RuntimeError):
    """The vehicles cannot be started as asked; the message says what and what was expected."""


@dataclass(frozen=True)
class InstancePlan:
    """One simulator process tree: instance ``start.index`` playing mission vehicle ``start``."""

    label: str
    """``PX4 instance 0`` etc., used in every message."""
    start: Start
    argv: tuple[str, ...]
    env: Mapping[str, str]
    """Added to the launcher's environment."""
    workdir: Path
    """Fresh for every start (parameters, eeprom, logs of the instance)."""
    log_path: Path
    mission_port: int
    """UDP port on 127.0.0.1 where the instance's HEARTBEAT (sysid ``start.sysid``) arrives."""
    ports: tuple[PortNeed, ...]
    """Ports the instance binds itself (checked before anything starts)."""
    px4_instance_lock: int | None = None
    """PX4 instance number whose /tmp/px4_lock-<n> must be free, None for ArduPilot."""


@dataclass(frozen=True)
class LaunchPlan:
    """Every instance of one start, and how to start them."""

    autopilot: str
    """``px4`` or ``ardupilot``."""
    instances: tuple[InstancePlan, ...]
    one_by_one: bool = False
    """Start instance k+1 only once instance k's HEARTBEAT arrived (sim_vehicle.py -I 0 kills
    every running SITL by name at start-up, so it must go first and finish that first)."""
    notes: tuple[str, ...] = field(default_factory=tuple)
    """Warnings to show before starting (e.g. a missing ``bc`` for PX4's speed factor)."""


def check_mission_link(start: Start, expected_port: int, sender: str) -> None:
    """Refuse a mission vehicle whose connection is not ``udpin`` on the port ``sender`` uses.

    The launchers do not move the autopilots' ports: the shipped missions follow PX4's and
    ArduPilot's conventions, and a mission that does not would wait for a vehicle that never
    talks to it.
    """
    if start.link_kind == "udpin" and start.link_port == expected_port:
        return
    raise LaunchError(
        f"mission vehicle {start.name} (sysid {start.sysid}) has connection "
        f"{start.connection!r}, but {sender} sends to UDP 127.0.0.1:{expected_port}: expected "
        f'connection: "udpin:127.0.0.1:{expected_port}"'
    )


def check_speedup(speedup: float) -> None:
    """Speed-ups are positive and finite; both autopilots take fractions."""
    if not (0.0 < speedup <= 100.0):
        raise LaunchError(f"--speedup {speedup:g}: expected a number in (0, 100]")

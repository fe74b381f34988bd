"""Emulated vehicles for users' tests: a context manager that starts N vehicles on free ports.

    from fcdapf_mav.emulator import emulated_vehicles

    with emulated_vehicles(n=3, speedup=20, autopilot="px4") as fleet:
        conn = mavutil.mavlink_connection(fleet.connection_strings[0])
        ...

Ports are chosen by the OS (never the SITL defaults), so tests can run in any order and in
parallel. The pytest plugin (pytest_plugin.py) wraps this as a fixture.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from fcdapf_mav.emulator.config import EmulatorConfig
from fcdapf_mav.emulator.emulator import Emulator
from fcdapf_mav.emulator.status import VehicleStatus


@contextmanager
def held_udp_ports(n: int, host: str = "127.0.0.1") -> Iterator[tuple[int, ...]]:
    """``n`` distinct loopback UDP ports held (bound) until the block ends, then free.

    Hold the ports a ground station will listen on while the emulator (or a relay) binds its
    own sockets with port 0: released before that, the operating system can hand one of them
    to the emulator (about one run in three at 100 vehicles: 100 picks among some 28,000
    ephemeral ports, and seen in the test suite at 3), and the link meant to listen there
    finds it in use."""
    socks: list[socket.socket] = []
    try:
        for _ in range(n):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(sock)
            sock.bind((host, 0))
        yield tuple(sock.getsockname()[1] for sock in socks)
    finally:
        for sock in socks:
            sock.close()


def free_udp_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """``n`` distinct UDP ports that were free a moment ago (bound together, then released);
    :func:`held_udp_ports` when sockets will be bound before the ports are used."""
    with held_udp_ports(n, host) as ports:
        return list(ports)


@dataclass
class EmulatedVehicles:
    """What ``emulated_vehicles`` yields: the running emulator and how to reach each vehicle."""

    emulator: Emulator
    connection_strings: list[str]
    """pymavlink connection strings, one per vehicle (``udpin:127.0.0.1:P`` / ``tcp:...``)."""
    mavsdk_urls: list[str]
    """MAVSDK connection URLs, one per vehicle (``udpin://127.0.0.1:P`` / ``tcpout://...``)."""

    def __len__(self) -> int:
        return len(self.connection_strings)

    def status(self, i: int) -> VehicleStatus:
        """A consistent copy of vehicle ``i``'s state (0-based; system id ``i + 1``)."""
        return self.emulator.vehicle_status(i)


def emulator_config(
    n: int = 1, autopilot: str = "px4", speedup: float = 10.0, **config: Any
) -> EmulatorConfig:
    """An ``EmulatorConfig`` for ``n`` vehicles on OS-chosen loopback ports."""
    if autopilot == "px4":
        config.setdefault("remote_ports", tuple(free_udp_ports(n)))
        config.setdefault("local_port_base", 0)
    else:
        config.setdefault("base_port", 0)
        config.setdefault("udp_out_base", None)
    return EmulatorConfig(n_vehicles=n, autopilot=autopilot, speedup=speedup, **config)  # type: ignore[arg-type]


@contextmanager
def emulated_vehicles(
    n: int = 1, speedup: float = 10.0, autopilot: str = "px4", **config: Any
) -> Iterator[EmulatedVehicles]:
    """Start ``n`` emulated vehicles (``speedup`` x real time) and stop them on exit.

    Extra keyword arguments are ``EmulatorConfig`` fields (``clock="manual"``,
    ``signing_key=...``, ``params={...}``, ``boot_time_s=...``).
    """
    hold = n if autopilot == "px4" and "remote_ports" not in config else 0
    with held_udp_ports(hold) as ports:  # the ground station's ports, while the emulator binds
        if ports:
            config["remote_ports"] = ports
        emu = Emulator(emulator_config(n, autopilot, speedup, **config))
        emu.start()
    try:
        yield EmulatedVehicles(emu, emu.connection_strings(), emu.mavsdk_urls())
    finally:
        emu.stop()


__all__ = [
    "EmulatedVehicles",
    "emulated_vehicles",
    "emulator_config",
    "free_udp_ports",
    "held_udp_ports",
]

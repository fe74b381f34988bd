"""The one place where the ground station meets the built-in emulator (``fcdapf_mav.emulator``).

The run needs from the emulator: N vehicles at the scenario's start positions (map frame, shared
local origin at the mission's ``home``), PX4 or ArduPilot flavour, paced at ``speedup``, each
vehicle sending to a loopback UDP port the ground station listens on (``udpin``), its simulated
time, and the scenario's moving obstacles published as ADSB_VEHICLE with ICAO address
``scenario_adapter.ADSB_ICAO_BASE + j``. Features the emulator does not offer yet raise
:class:`EmulatorUnavailable` naming them.
"""

from __future__ import annotations

import inspect
import socket
from dataclasses import dataclass
from typing import Any

from fcdapf_mav.gcs.clock import Clock, ScaledClock, SourceClock
from fcdapf_mav.gcs.errors import GcsError


class EmulatorUnavailable(GcsError):
    """The built-in emulator is missing, or lacks a feature this mission needs."""


@dataclass
class EmulatorHandle:
    """A running emulator: endpoints per vehicle (GCS side), sysids, clock, stop()."""

    emulator: Any
    connections: list[str]
    sysids: list[int]
    clock: Clock
    home: Any

    def stop(self) -> None:
        """Stop the emulator (idempotent on its side)."""
        self.emulator.stop()


def _free_udp_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((host, 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def start(mission: Any, speedup: float, **options: Any) -> EmulatorHandle:
    """Start the in-process emulator for ``mission``; returns its handle."""
    try:
        from fcdapf_mav.emulator import Emulator
        from fcdapf_mav.emulator.config import EmulatorConfig
        from fcdapf_mav.emulator.geo import GeoPoint as EmuGeo
    except ImportError as exc:
        raise EmulatorUnavailable(
            f"the built-in emulator cannot be imported ({exc}); give every "
            "vehicle a connection to fly external vehicles"
        ) from exc
    sc = mission.scenario
    n = sc.n
    ports = _free_udp_ports(n)
    fields = set(inspect.signature(EmulatorConfig).parameters)
    kwargs: dict[str, Any] = {
        "n_vehicles": n,
        "autopilot": mission.emulator_autopilot,
        "speedup": speedup,
        "remote_ports": tuple(ports),
        "local_port_base": 0,
    }
    if mission.home is not None:
        h = mission.home
        kwargs["home"] = EmuGeo(h.lat_deg, h.lon_deg, h.alt_m)
    wanted = {
        "starts_ne_m": [tuple(map(float, p)) for p in sc.starts_ne_m],
        "moving_obstacles": sc.world.moving.obstacles,
    }
    missing = [k for k in ("starts_ne_m",) if k not in fields]
    if missing:
        raise EmulatorUnavailable(
            "EmulatorConfig lacks " + ", ".join(missing) + ": the vehicles must start at the "
            "scenario's start positions (map frame)"
        )
    for k, v in wanted.items():
        if k in fields:
            kwargs[k] = v
    if len(sc.world.moving) and "moving_obstacles" not in fields:
        raise EmulatorUnavailable(
            "EmulatorConfig lacks moving_obstacles (published as "
            "ADSB_VEHICLE): this mission has moving obstacles"
        )
    kwargs.update({k: v for k, v in options.items() if k in fields})
    emu = Emulator(EmulatorConfig(**kwargs))
    emu.start()
    t_fn = getattr(emu, "now_s", None) or getattr(emu, "t_s", None)
    clock: Clock
    if callable(t_fn):
        clock = SourceClock(t_fn, speedup)
    elif isinstance(t_fn, float):
        clock = SourceClock(lambda: float(emu.t_s), speedup)
    else:
        clock = ScaledClock(speedup)
    return EmulatorHandle(
        emulator=emu,
        connections=[f"udpin:127.0.0.1:{p}" for p in ports],
        sysids=[i + 1 for i in range(n)],
        clock=clock,
        home=mission.home,
    )


def mavsdk_connection(handle: EmulatorHandle, i: int) -> str:
    """The MAVSDK URL of vehicle ``i``'s endpoint."""
    return handle.connections[i].replace("udpin:", "udpin://", 1)

"""The built-in emulator in a process of its own (``fcdapf-gcs --emulator-process``).

The same vehicles as the in-process emulator (:func:`.emulator_adapter.emulator_fields`: the
scenario's starts, one shared map frame at ``home``, the moving obstacles waiting for the
planning start), run by ``python -m fcdapf_mav.emulator.child`` on its own wall clock at
``speedup``. The ground station reaches it only over MAVLink on loopback and reads its time
from each vehicle's ``time_boot_ms``, as it does external vehicles: what a hundred vehicles
need, whose emulation would otherwise share the ground station's interpreter lock
(docs/ground-station.md, "100 vehicles"). Lockstep needs the emulator's manual clock, so it is
in-process only.

The handle offers what the runner asks of an emulator outside lockstep: the connections and
system ids, ``home``, :meth:`EmulatorProcess.start_world` and :meth:`EmulatorProcess.stop`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import selectors
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import IO, TYPE_CHECKING, Any

from fcdapf_mav.gcs.emulator_adapter import EmulatorUnavailable, emulator_fields, ports_to_hold
from fcdapf_mav.geo import GeoPoint

if TYPE_CHECKING:
    from fcdapf_mav.gcs.mission import Mission

logger = logging.getLogger(__name__)

START_WALL_S = 60.0
"""Wall seconds the child may take to import, compile its kernels and bind every endpoint."""
REPLY_WALL_S = 10.0
"""Wall seconds the child may take to answer a request."""
STOP_WALL_S = 10.0
"""Wall seconds the child may take to stop after its stdin closed, before it is killed."""


def _jsonable(fields: dict[str, Any]) -> dict[str, Any]:
    """The config fields as ``EmulatorConfig.from_mapping`` reads them back."""
    out: dict[str, Any] = {}
    for key, value in fields.items():
        if isinstance(value, GeoPoint):
            value = [value.lat_deg, value.lon_deg, value.alt_m]
        elif isinstance(value, bytes):
            value = value.hex()
        elif key == "traffic":
            value = [dataclasses.asdict(t) for t in value]
        out[key] = value
    return out


def _read_line(stream: IO[str], timeout_s: float, what: str) -> dict[str, Any]:
    """One JSON line from the child within ``timeout_s`` wall seconds.

    Raises:
        EmulatorUnavailable: nothing within the time, the child closed its stdout, or the line
            is no JSON object.
    """
    with selectors.DefaultSelector() as sel:
        sel.register(stream, selectors.EVENT_READ)
        if not sel.select(timeout_s):
            raise EmulatorUnavailable(f"the emulator process sent no {what} within {timeout_s:g} s")
    line = stream.readline()
    if not line:
        raise EmulatorUnavailable(f"the emulator process ended before its {what} (see its stderr)")
    try:
        obj = json.loads(line)
    except ValueError:
        obj = None
    if not isinstance(obj, dict):
        raise EmulatorUnavailable(f"the emulator process sent {line.strip()!r} for its {what}")
    if "error" in obj:
        raise EmulatorUnavailable(f"the emulator process refused: {obj['error']}")
    return obj


@dataclass
class EmulatorProcess:
    """A running emulator child: endpoints, system ids, home, world start, stats, stop."""

    process: subprocess.Popen[str]
    connections: list[str]
    sysids: list[int]
    home: GeoPoint
    """Geodetic position of the map origin."""
    final_stats: dict[str, Any] | None = None
    """The counters of :meth:`stats` as the emulator stopped (None before :meth:`stop`)."""

    def _ask(self, op: str) -> dict[str, Any]:
        stdin, stdout = self.process.stdin, self.process.stdout
        assert stdin is not None and stdout is not None
        try:
            stdin.write(json.dumps({"op": op}) + "\n")
            stdin.flush()
        except (BrokenPipeError, ValueError) as exc:  # ended, or its pipe closed by stop()
            raise EmulatorUnavailable(f"the emulator process is gone ({exc})") from exc
        return _read_line(stdout, REPLY_WALL_S, f"answer to {op!r}")

    def start_world(self) -> float:
        """Start the world's clock (moving obstacles leave their first waypoint); returns the
        emulator's vehicle time of that instant (s)."""
        return float(self._ask("world")["world_s"])

    def stats(self) -> dict[str, Any]:
        """The scheduler's counters: ``vehicle_time_s``, ``wall_time_s``, ``lag_resets``,
        ``ticks``, and ``cpu_s`` the child's processor time (s)."""
        return self._ask("stats")

    def stop(self) -> None:
        """Keep the child's last counters (:attr:`final_stats`), close its stdin (it stops its
        vehicles and exits); kill it if it does not within ``STOP_WALL_S``. Idempotent."""
        p = self.process
        if p.stdin is not None and not p.stdin.closed:
            if p.poll() is None:
                try:
                    self.final_stats = self.stats()
                except EmulatorUnavailable as exc:
                    logger.warning("emulator process %d: no final counters (%s)", p.pid, exc)
            try:
                p.stdin.close()
            except BrokenPipeError:
                pass
        try:
            p.wait(STOP_WALL_S)
        except subprocess.TimeoutExpired:
            logger.error("emulator process %d did not stop; killing it", p.pid)
            p.kill()
            p.wait(STOP_WALL_S)
        if p.stdout is not None:
            p.stdout.close()


def start(mission: Mission, speedup: float, **options: Any) -> EmulatorProcess:
    """Start the emulator child for ``mission`` on its own wall clock at ``speedup``.

    Raises:
        EmulatorUnavailable: the config is refused, or the child does not come up.
    """
    from fcdapf_mav.emulator.harness import held_udp_ports

    t0 = time.monotonic()
    # the ground station's ports held until the child has bound its own (held_udp_ports)
    with held_udp_ports(ports_to_hold(mission, options)) as ports:
        if ports:
            options = {**options, "remote_ports": ports}
        fields = _jsonable(emulator_fields(mission, speedup, **options))
        fields["clock"] = "wall"
        proc = subprocess.Popen(
            [sys.executable, "-m", "fcdapf_mav.emulator.child"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        handle = EmulatorProcess(proc, [], [], mission.home or GeoPoint(*fields["home"]))
        try:
            assert proc.stdin is not None and proc.stdout is not None
            proc.stdin.write(json.dumps(fields) + "\n")
            proc.stdin.flush()
            ready = _read_line(proc.stdout, START_WALL_S, "ready line")
        except BaseException:
            handle.stop()
            raise
    handle.connections = [str(c) for c in ready["connections"]]
    handle.sysids = [i + 1 for i in range(len(handle.connections))]
    logger.info(
        "emulator process %d: %d vehicles at %gx, up in %.1f s",
        proc.pid,
        len(handle.connections),
        speedup,
        time.monotonic() - t0,
    )
    return handle

"""``fcdapf-gcs traffic``: a simulated ADS-B receiver playing a mission's moving obstacles.

For flying a mission with moving obstacles against external vehicles (PX4 or ArduPilot SITL):
real SITL has no scripted intruder, so this plays the scenario's moving obstacles as
ADSB_VEHICLE, as a receiver on the ground station's ``traffic`` link would report them::

    fcdapf-gcs traffic --mission missions/v_formation_exp3_ardupilot_sitl.yaml --speedup 10

It sends to the mission's ``traffic.connection`` (``udpin:H:P`` there is ``udpout:H:P`` here),
each obstacle at ``rate_hz`` of vehicle time, ICAO ``ADSB_ICAO_BASE + j`` for obstacle ``j``,
positions about the mission's ``home``. The obstacles wait at their first waypoint until the
ground station's planning-start STATUSTEXT arrives (the scenario's ``t = 0``; ``--now`` starts
at once), then fly their paths at the scenario's speeds, the clock running at ``--speedup`` x
wall time (match the simulator's speed-up).
"""

from __future__ import annotations

import argparse
import logging
import select
import socket
import sys
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.endpoint import EndpointError
from fcdapf_mav.geo import GeoPoint
from fcdapf_mav.logs.context import PLANNING_START_TEXT

if TYPE_CHECKING:  # the emulator and the mission reader stay unimported until a source is built
    from fcdapf_mav.emulator.traffic import TrafficSpec
    from fcdapf_mav.gcs.mission import Mission

logger = logging.getLogger(__name__)

RATE_HZ = 2.0
"""Reports per obstacle per second of vehicle time (an ADS-B receiver: about 1-2 Hz)."""
RECEIVER_SYSID = 200
MAV_COMP_ID_ADSB = codec.MAV_COMP_ID_ADSB


class TrafficSource:
    """Plays ``specs`` (emulator ``TrafficSpec``) about ``home`` to ``host:port`` over UDP."""

    def __init__(
        self,
        specs: Sequence[TrafficSpec],
        home: GeoPoint,
        host: str,
        port: int,
        speedup: float = 1.0,
        rate_hz: float = RATE_HZ,
        start_now: bool = False,
    ) -> None:
        if not speedup > 0 or not rate_hz > 0:
            raise ValueError(f"speedup and rate_hz must be > 0, got {speedup}, {rate_hz}")
        self.specs = list(specs)
        self.home = home
        self.address = (host, port)
        self.speedup = float(speedup)
        self.rate_hz = float(rate_hz)
        self._mav = codec.new_mavlink(RECEIVER_SYSID, MAV_COMP_ID_ADSB)
        self._parser = codec.new_mavlink(0, 0)
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.started = threading.Event()
        """Set when the obstacles start moving (planning start, or at once with start_now)."""
        if start_now:
            self.started.set()
        self._epoch_wall: float | None = time.monotonic() if start_now else None
        self.sent = 0

    def start(self) -> TrafficSource:
        """Open the socket and start sending (a thread)."""
        sock = socket.socket(
            socket.AF_INET6 if ":" in self.address[0] else socket.AF_INET, socket.SOCK_DGRAM
        )
        sock.setblocking(False)
        self._sock = sock
        self._thread = threading.Thread(target=self._run, name="traffic-source", daemon=True)
        self._thread.start()
        return self

    def t_s(self) -> float:
        """Scenario time (s): 0 until planning starts, then vehicle time since."""
        if self._epoch_wall is None:
            return 0.0
        return (time.monotonic() - self._epoch_wall) * self.speedup

    def _run(self) -> None:
        period_wall = 1.0 / (self.rate_hz * self.speedup)
        next_wall = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_wall:
                self._send_all()
                next_wall = max(next_wall + period_wall, now)
            self._listen(max(0.0, min(next_wall - time.monotonic(), 0.05)))

    def _send_all(self) -> None:
        sock = self._sock
        if sock is None:
            return
        t = self.t_s()
        for spec in self.specs:
            msg = self._mav.adsb_vehicle_encode(*spec.adsb_values(t, self.home))
            buf = bytes(msg.pack(self._mav))
            self._mav.seq = (self._mav.seq + 1) % 256
            try:
                sock.sendto(buf, self.address)
                self.sent += 1
            except OSError:  # nobody listening yet
                pass

    def _listen(self, wait_s: float) -> None:
        """The ground station's planning-start STATUSTEXT starts the obstacles."""
        sock = self._sock
        if sock is None:
            return
        try:
            if not select.select([sock], [], [], wait_s)[0]:
                return
            data = sock.recv(65535)
        except OSError:
            return
        for m in self._parser.parse_buffer(data) or []:
            if m.get_type() == "STATUSTEXT" and not self.started.is_set():
                text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
                if text.rstrip("\x00").startswith(PLANNING_START_TEXT):
                    self._epoch_wall = time.monotonic()
                    self.started.set()
                    logger.info("traffic: planning started; obstacles moving")

    def stop(self) -> None:
        """Stop sending (idempotent)."""
        self._stop.set()
        th, self._thread = self._thread, None
        if th is not None:
            th.join(2.0)
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()


def source_for(mission: Mission, speedup: float, start_now: bool = False) -> TrafficSource:
    """The source playing ``mission``'s moving obstacles to its ``traffic`` connection.

    Raises:
        ValueError: the mission has no traffic connection, or one that cannot be sent to.
    """
    from fcdapf_mav.gcs.emulator_adapter import traffic_specs

    if mission.traffic is None:
        raise ValueError(
            f"{mission.source}: no traffic: {{connection: ...}} in the mission: the ground "
            "station would not listen for ADS-B reports"
        )
    conn = mission.traffic
    if conn.kind not in ("udpin", "udpout"):
        raise ValueError(f"traffic connection {conn}: the simulated receiver speaks UDP only")
    host = "127.0.0.1" if conn.host in ("0.0.0.0", "") else conn.host
    specs = traffic_specs(mission)
    if not specs:
        raise ValueError(f"{mission.source}: the scenario has no moving obstacles to play")
    return TrafficSource(specs, mission.home, host, conn.port, speedup, start_now=start_now)


def main(argv: Sequence[str]) -> int:
    """``fcdapf-gcs traffic --mission M [--speedup K] [--now]``: 0 on Ctrl-C, 2 on bad input."""
    p = argparse.ArgumentParser(
        prog="fcdapf-gcs traffic",
        description="Play a mission's moving obstacles as ADSB_VEHICLE to its traffic link "
        "(a simulated ADS-B receiver for SITL flights); Ctrl-C stops.",
    )
    p.add_argument("--mission", required=True)
    p.add_argument("--speedup", type=float, default=1.0, help="the simulator's speed-up")
    p.add_argument("--now", action="store_true", help="start moving at once")
    try:
        args = p.parse_args(list(argv))
    except SystemExit as exc:
        return 2 if exc.code else 0
    from fcdapf_mav.gcs.mission import MissionError, load_mission

    try:
        source = source_for(load_mission(args.mission), args.speedup, args.now)
    except (MissionError, ValueError, EndpointError) as exc:
        print(f"fcdapf-gcs traffic: {exc}", file=sys.stderr)
        return 2
    source.start()
    print(
        f"playing {len(source.specs)} moving obstacles to udp {source.address[0]}:"
        f"{source.address[1]} at {source.speedup:g}x; waiting for planning start",
        flush=True,
    )
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        source.stop()
    return 0


__all__ = ["TrafficSource", "main", "source_for"]

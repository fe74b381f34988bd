"""An injection burst in progress: hostile datagrams sent from sockets of the relay's own.

The relay's loop calls ``step`` each pass; a burst with ``rate_hz`` sends what is due by then, one
without sends up to ``BATCH`` per pass, so a 10,000-datagram burst never stalls forwarding. The
``source_ports`` sockets are opened as first needed, all stay open until the burst ends (so the
target really sees that many distinct source ports), then are closed.
"""

from __future__ import annotations

import logging
import random
import socket
from collections import Counter
from collections.abc import Callable

from fcdapf_mav.relay.addresses import Address, family_of
from fcdapf_mav.relay.hostile import FrameFactory, Ids, InjectSpec, build

log = logging.getLogger(__name__)

BATCH = 256
"""Most datagrams one burst sends per loop pass."""


class InjectionJob:
    """One burst on one link toward the ground station or the vehicle."""

    def __init__(self, link: str, spec: InjectSpec, rng: random.Random, start_mono: float) -> None:
        self.link = link
        self.spec = spec
        self.rng = rng
        self.start_mono = start_mono
        self.sent = 0
        self.skipped = 0
        """Datagrams not sent: no destination yet (vehicle target) or a socket error."""
        self.errors = 0
        self.by_kind: Counter[str] = Counter()
        self._socks: list[socket.socket] = []
        self._ports: set[int] = set()
        self._factory = FrameFactory()
        self._open_failed = False

    @property
    def done(self) -> bool:
        return self.sent + self.skipped >= self.spec.count

    @property
    def source_ports_used(self) -> int:
        return len(self._ports)

    def next_due(self) -> float:
        """Monotonic time at which the next datagram is due."""
        if self.spec.rate_hz is None:
            return self.start_mono
        return self.start_mono + (self.sent + self.skipped) / self.spec.rate_hz

    def step(
        self,
        now_mono: float,
        destination: Address | None,
        vehicle_sysid: int | None,
        on_sent: Callable[[bool], None],
    ) -> None:
        """Send what is due at ``now_mono`` (at most ``BATCH``); ``on_sent(ok)`` per datagram."""
        spec = self.spec
        due = spec.count - self.sent - self.skipped
        if spec.rate_hz is not None:
            due = min(
                due, int((now_mono - self.start_mono) * spec.rate_hz) + 1 - self.sent - self.skipped
            )
        ids = Ids(vehicle_sysid, spec)
        for _ in range(max(0, min(due, BATCH))):
            if destination is None:
                self.skipped += 1
                on_sent(False)
                continue
            kind, data = build(spec.kind, self.rng, ids, self._factory)
            sock = self._socket(destination[0])
            ok = False
            if sock is not None:
                try:
                    sock.sendto(data, destination)
                    ok = True
                except OSError:
                    self.errors += 1
            if ok:
                self.sent += 1
                self.by_kind[kind] += 1
            else:
                self.skipped += 1
            on_sent(ok)

    def _socket(self, host: str) -> socket.socket | None:
        """The next source socket in turn; a new one while fewer than ``source_ports`` exist."""
        if len(self._socks) < self.spec.source_ports and not self._open_failed:
            s = self._open(host)
            if s is not None:
                return s
        if not self._socks:
            return None
        return self._socks[(self.sent + self.skipped) % len(self._socks)]

    def _open(self, host: str) -> socket.socket | None:
        try:
            s = socket.socket(family_of(host), socket.SOCK_DGRAM)
        except OSError as exc:  # out of file descriptors: go on with the ones we have
            log.warning("injection on %s: cannot open a source socket: %s", self.link, exc)
            self._open_failed = True
            return None
        try:
            s.setblocking(False)
            s.bind((host, 0))
        except OSError as exc:
            log.warning("injection on %s: cannot bind a source socket: %s", self.link, exc)
            s.close()
            self._open_failed = True
            return None
        self._socks.append(s)
        self._ports.add(s.getsockname()[1])
        return s

    def close(self) -> None:
        for s in self._socks:
            s.close()
        self._socks.clear()

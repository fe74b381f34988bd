"""Runtime state of one link: its two sockets, what it learned about the vehicle, and per
direction the rules, the seeded generator, the cut, the held-back units and the counters.

Owned by the relay's loop thread (callers hold the relay's lock). Sending never raises: a full
buffer or nobody listening costs the datagram and a counter.
"""

from __future__ import annotations

import errno
import logging
import math
import random
import socket

from fcdapf_mav.relay.addresses import Address, family_of, format_address
from fcdapf_mav.relay.config import LinkConfig
from fcdapf_mav.relay.counters import DirectionCounters, LinkCounters
from fcdapf_mav.relay.errors import RelayIOError
from fcdapf_mav.relay.faults import TO_GCS, TO_VEHICLE, Faults

log = logging.getLogger(__name__)


class Side:
    """One direction of one link."""

    __slots__ = (
        "counters",
        "cut_base",
        "cut_clock",
        "cut_source",
        "cut_until",
        "direction",
        "held",
        "rng",
        "rules",
    )

    def __init__(
        self, direction: str, rules: tuple[Faults, ...], seed: str, counters: DirectionCounters
    ) -> None:
        self.direction = direction
        self.rules = tuple(r for r in rules if r.active)
        self.rng = random.Random(seed)
        self.counters = counters
        self.held: list[tuple[float, bytes, int]] = []
        """Units held back for reordering: (release deadline, payload, copies)."""
        self.cut_until: float | None = None
        """None: not cut; else the end time on ``cut_clock`` (inf: until restored)."""
        self.cut_clock = "wall"
        self.cut_base = 0
        self.cut_source = ""

    @property
    def is_cut(self) -> bool:
        return self.cut_until is not None


class LinkState:
    """One vehicle's link through the relay."""

    def __init__(
        self, index: int, cfg: LinkConfig, rules: dict[str, tuple[Faults, ...]], seed: int
    ) -> None:
        self.index = index
        self.cfg = cfg
        self.name = cfg.name
        self.counters = LinkCounters()
        self.sides = {
            TO_GCS: Side(
                TO_GCS, rules[TO_GCS], f"{seed}/{cfg.name}/{TO_GCS}", self.counters.to_gcs
            ),
            TO_VEHICLE: Side(
                TO_VEHICLE,
                rules[TO_VEHICLE],
                f"{seed}/{cfg.name}/{TO_VEHICLE}",
                self.counters.to_vehicle,
            ),
        }
        self.vsock: socket.socket | None = None
        """Bound to ``cfg.listen``: the vehicle sends here, and hears the ground station from
        here."""
        self.gsock: socket.socket | None = None
        """The relay's own socket toward the ground station (an OS-chosen port)."""
        self.vehicle_addr: Address | None = None
        self.vehicle_sysid: int | None = None
        self.vehicle_time_s: float | None = None
        self.injections = 0

    def open(self, buffer_bytes: int) -> None:
        """Bind both sockets (non-blocking); ``RelayIOError`` if the listen port is taken."""
        self.vsock = _udp(self.cfg.listen, buffer_bytes, f"link {self.name}: listen")
        try:
            self.gsock = _udp((self.cfg.gcs[0], 0), buffer_bytes, f"link {self.name}: gcs side")
        except RelayIOError:
            self.close()
            raise

    def close(self) -> None:
        for s in (self.vsock, self.gsock):
            if s is not None:
                s.close()
        self.vsock = self.gsock = None

    def listen_address(self) -> Address:
        if self.vsock is None:
            return self.cfg.listen
        name = self.vsock.getsockname()
        return name[0], name[1]

    def gcs_side_address(self) -> Address | None:
        if self.gsock is None:
            return None
        name = self.gsock.getsockname()
        return name[0], name[1]

    def send(self, direction: str, payload: bytes, copies: int = 1) -> None:
        """Send one unit ``copies`` times (unless that direction is cut now)."""
        side = self.sides[direction]
        c = side.counters
        if side.cut_until is not None:
            c.cut += 1
            return
        if direction == TO_GCS:
            sock, dest = self.gsock, self.cfg.gcs
        else:
            sock, dest = self.vsock, self.vehicle_addr
        if dest is None or sock is None:
            c.no_destination += copies
            return
        for _ in range(copies):
            try:
                sock.sendto(payload, dest)
            except OSError as exc:  # full buffer, nobody listening: lose it, never raise
                c.send_errors += 1
                if c.send_errors == 1:
                    log.info(
                        "link %s %s: sendto %s: %s", self.name, direction, format_address(dest), exc
                    )
                continue
            c.tx_datagrams += 1
            c.tx_bytes += len(payload)

    def release_held(self, direction: str) -> None:
        """Send every held-back unit of ``direction`` (after the unit that overtook them)."""
        side = self.sides[direction]
        if side.held:
            held, side.held = side.held, []
            for _, payload, copies in held:
                self.send(direction, payload, copies)

    def next_held_deadline(self) -> float:
        t = math.inf
        for side in self.sides.values():
            for deadline, _, _ in side.held:
                t = min(t, deadline)
        return t


def _udp(address: Address, buffer_bytes: int, what: str) -> socket.socket:
    sock = socket.socket(family_of(address[0]), socket.SOCK_DGRAM)
    try:
        sock.setblocking(False)
        for opt in (socket.SO_RCVBUF, socket.SO_SNDBUF):
            try:
                sock.setsockopt(socket.SOL_SOCKET, opt, buffer_bytes)
            except OSError:  # pragma: no cover - the kernel clamps rather than refuses
                pass
        sock.bind(address)
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            reason = "port in use (another relay, or the ground station itself?)"
        else:
            reason = exc.strerror or str(exc)
        raise RelayIOError(what, address, reason) from exc
    return sock

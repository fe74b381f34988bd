"""The relay's data path: one datagram in, zero or more datagrams out, now or later.

``Forwarder.handle`` counts the datagram and its frames, learns the vehicle's address (last source
seen on the vehicle side), system id (first CRC-valid component-1 HEARTBEAT) and time
(``time_boot_ms`` of CRC-valid telemetry from that system), then drops it if the direction is cut,
forwards it unchanged if the direction has no rules, or else applies the rules
(``pipeline.apply_rules``) and sends each resulting unit at once, holds it back (reorder) or
pushes it onto the heap of delayed deliveries that ``run_due`` serves.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.relay.addresses import Address, format_address
from fcdapf_mav.relay.faults import TO_GCS
from fcdapf_mav.relay.frames import (
    FRAME,
    HEARTBEAT_ID,
    JUNK,
    TIME_BOOT_OFFSETS,
    Chunk,
    split,
    time_boot_ms,
)
from fcdapf_mav.relay.links import LinkState
from fcdapf_mav.relay.pipeline import apply_rules

Emit = Callable[..., None]
"""``emit(event, link_state, **fields)``."""


class Forwarder:
    """Per-datagram processing and the delayed-delivery heap for a set of links."""

    def __init__(
        self,
        links: Sequence[LinkState],
        emit: Emit,
        on_vehicle_time: Callable[[LinkState, float], None],
    ) -> None:
        self._links = list(links)
        self._emit = emit
        self._on_vehicle_time = on_vehicle_time
        self.heap: list[tuple[float, int, int, str, bytes, int, bool, float]] = []
        """Delayed units: (due, seq, link index, direction, payload, copies, held, hold max)."""
        self._seq = itertools.count()

    def pending(self) -> int:
        """Units delayed or held back (lost if the relay stops now)."""
        return len(self.heap) + sum(len(s.held) for ls in self._links for s in ls.sides.values())

    def clear(self) -> None:
        self.heap.clear()
        for ls in self._links:
            for side in ls.sides.values():
                side.held.clear()

    def handle(
        self, link: LinkState, direction: str, data: bytes, addr: Address, now: float
    ) -> None:
        """Process one datagram received at monotonic time ``now``."""
        side = link.sides[direction]
        c = side.counters
        c.rx_datagrams += 1
        c.rx_bytes += len(data)
        chunks = split(data)
        msgs = c.messages
        for ch in chunks:
            if ch.kind == FRAME:
                c.rx_frames += 1
            elif ch.kind == JUNK:
                c.rx_junk += 1
            else:
                c.rx_truncated += 1
            name = ch.name
            msgs[name] = msgs.get(name, 0) + 1
        if direction == TO_GCS:
            if addr != link.vehicle_addr:
                self._emit(
                    "vehicle_address",
                    link,
                    address=format_address(addr),
                    previous=None
                    if link.vehicle_addr is None
                    else format_address(link.vehicle_addr),
                )
                link.vehicle_addr = addr
            self._learn(link, chunks, data, now)
        if side.cut_until is not None:
            c.cut += 1
            return
        if not side.rules:
            link.send(direction, data)
            link.release_held(direction)
            return

        def emit(event: str, **fields: Any) -> None:
            self._emit(event, link, direction=direction, **fields)

        for u in apply_rules(data, chunks, side.rules, side.rng, c, emit):
            payload = u.payload()
            if u.delay_s > 0:
                heapq.heappush(
                    self.heap,
                    (
                        now + u.delay_s,
                        next(self._seq),
                        link.index,
                        direction,
                        payload,
                        u.copies,
                        u.held,
                        u.hold_max_s,
                    ),
                )
            elif u.held:
                side.held.append((now + u.hold_max_s, payload, u.copies))
            else:
                link.send(direction, payload, u.copies)
                link.release_held(direction)

    def _learn(self, link: LinkState, chunks: list[Chunk], data: bytes, now: float) -> None:
        t_ms = None
        for ch in chunks:
            if ch.kind != FRAME:
                continue
            if ch.msgid == HEARTBEAT_ID:
                if (
                    link.vehicle_sysid is None
                    and ch.compid == mavlink2.MAV_COMP_ID_AUTOPILOT1
                    and ch.crc_ok(data)
                ):
                    link.vehicle_sysid = ch.sysid
                    self._emit("vehicle_sysid", link, sysid=ch.sysid)
            elif ch.msgid in TIME_BOOT_OFFSETS:
                if link.vehicle_sysid in (None, ch.sysid) and ch.crc_ok(data):
                    t_ms = time_boot_ms(ch, data)
        if t_ms is not None:
            link.vehicle_time_s = t_ms / 1000.0
            self._on_vehicle_time(link, now)

    def run_due(self, now: float) -> None:
        """Deliver what is due at ``now``; release held units whose wait ran out."""
        heap = self.heap
        while heap and heap[0][0] <= now:
            _, _, index, direction, payload, copies, held, hold_max = heapq.heappop(heap)
            link = self._links[index]
            if held:
                link.sides[direction].held.append((now + hold_max, payload, copies))
            else:
                link.send(direction, payload, copies)
                link.release_held(direction)
        for link in self._links:
            for direction, side in link.sides.items():
                if side.held and min(d for d, _, _ in side.held) <= now:
                    link.release_held(direction)

    def next_due(self) -> float:
        """Monotonic time of the next delivery or release (inf: none)."""
        t = self.heap[0][0] if self.heap else math.inf
        for link in self._links:
            t = min(t, link.next_held_deadline())
        return t

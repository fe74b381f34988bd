"""Wait until each instance's HEARTBEAT arrives on the mission's UDP port.

The launchers call the vehicles "up" only when the mission itself could hear them: a HEARTBEAT
from the instance's system id (an autopilot, not a ground station) on exactly the port the
mission's ``udpin:127.0.0.1:<port>`` listens on. The sockets bind without SO_REUSEADDR, so a
program already listening there is reported rather than shared with, and they are closed
before :func:`wait_heartbeats` returns, so the ground station can bind the ports next.
"""

from __future__ import annotations

import selectors
import socket
import time
from collections.abc import Callable, Container, Sequence
from dataclasses import dataclass
from typing import Any

MAV_AUTOPILOT_INVALID = 8
"""Ground stations and companions send HEARTBEAT with this autopilot value."""
HEARTBEAT_ID = 0
POLL_S = 0.2
"""Longest wait between checks of ``should_stop`` and of the processes (wall s)."""


@dataclass(frozen=True)
class Target:
    """Whose HEARTBEAT to wait for, and where."""

    index: int
    sysid: int
    port: int
    label: str


class WaitAborted(Exception):
    """Raised by :func:`wait_heartbeats` when ``check`` names a reason to stop waiting."""


def wait_heartbeats(
    targets: Sequence[Target],
    timeout_s: float,
    check: Callable[[], str | None],
    on_heartbeat: Callable[[Target, float], None] | None = None,
) -> dict[int, float]:
    """Wall time (``time.time()``) of the first HEARTBEAT of every target, by index.

    ``check()`` is called at least every ``POLL_S``; a non-None answer (an instance died, a
    signal arrived) ends the wait with :class:`WaitAborted` carrying it. Raises
    ``TimeoutError`` naming the targets still silent after ``timeout_s`` and ``OSError`` if a
    port cannot be bound.
    """
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    sel = selectors.DefaultSelector()
    socks: list[socket.socket] = []
    got: dict[int, float] = {}
    try:
        for t in targets:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            s.bind(("127.0.0.1", t.port))
            s.setblocking(False)
            parser = mavlink.MAVLink(None)
            parser.robust_parsing = True
            sel.register(s, selectors.EVENT_READ, (t, parser))
        deadline = time.monotonic() + timeout_s
        while len(got) < len(targets):
            reason = check()
            if reason is not None:
                raise WaitAborted(reason)
            left = deadline - time.monotonic()
            if left <= 0:
                silent = [
                    f"{t.label} (sysid {t.sysid}, udp {t.port})"
                    for t in targets
                    if t.index not in got
                ]
                raise TimeoutError(f"no HEARTBEAT within {timeout_s:g} s from {', '.join(silent)}")
            for key, _ in sel.select(min(POLL_S, left)):
                target, parser = key.data
                _read(key.fileobj, target, parser, got, on_heartbeat)
                if target.index in got:  # heard: stop reading (and parsing) that port
                    sel.unregister(key.fileobj)
                    key.fileobj.close()
        return got
    finally:
        sel.close()
        for s in socks:
            s.close()


def frames_with_ids(data: bytes, ids: Container[int]) -> list[bytes]:
    """The frames (MAVLink 1 or 2) in one datagram whose message id is in ``ids``, found from
    the headers alone.

    A PX4 instance sped up 10 times sends thousands of messages a second; parsing them all in
    Python would take CPU from the instances being booted or measured, so only the frames a
    caller reads are handed to the parser.
    """
    out, k = [], 0
    while k + 8 <= len(data):
        if data[k] == 0xFD and k + 10 <= len(data):
            size = 12 + data[k + 1] + (13 if data[k + 2] & 1 else 0)
            msgid = data[k + 7] | data[k + 8] << 8 | data[k + 9] << 16
        elif data[k] == 0xFE:
            size, msgid = 8 + data[k + 1], data[k + 5]
        else:
            k += 1
            continue
        if msgid in ids:
            out.append(data[k : k + size])
        k += size
    return out


def heartbeat_frames(data: bytes) -> list[bytes]:
    """The HEARTBEAT frames in one datagram (see ``frames_with_ids``)."""
    return frames_with_ids(data, (HEARTBEAT_ID,))


def _read(
    sock: socket.socket,
    target: Target,
    parser: Any,
    got: dict[int, float],
    on_heartbeat: Callable[[Target, float], None] | None,
) -> None:
    while True:
        try:
            data = sock.recv(65535)
        except (BlockingIOError, InterruptedError):
            return
        for frame in heartbeat_frames(data):
            for msg in parser.parse_buffer(frame) or []:
                if (
                    msg.get_type() == "HEARTBEAT"
                    and msg.get_srcSystem() == target.sysid
                    and msg.autopilot != MAV_AUTOPILOT_INVALID
                ):
                    got[target.index] = time.time()
                    if on_heartbeat is not None:
                        on_heartbeat(target, got[target.index])
                    return

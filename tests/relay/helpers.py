"""Helpers for the relay tests: loopback peers standing in for a vehicle and a ground station,
MAVLink 2 frame builders, a parser, and a paced sender."""

from __future__ import annotations

import os
import socket
import time
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.relay import Relay

BUF = 4 << 20


class Peer:
    """A bound loopback UDP socket with waiting receives (never sleeps: blocks with a timeout)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, BUF)
        self.sock.bind(("127.0.0.1", 0))
        self.address: tuple[str, int] = self.sock.getsockname()

    @property
    def port(self) -> int:
        return self.address[1]

    def send(self, data: bytes, to: tuple[str, int]) -> None:
        self.sock.sendto(data, to)

    def recv(self, timeout_s: float = 3.0) -> tuple[bytes, tuple[str, int]]:
        """One datagram; fails the test on timeout."""
        self.sock.settimeout(timeout_s)
        try:
            return self.sock.recvfrom(65535)
        except TimeoutError:
            raise AssertionError(
                f"nothing arrived at {self.address} within {timeout_s} s"
            ) from None

    def recv_n(self, n: int, timeout_s: float = 5.0) -> list[tuple[bytes, tuple[str, int]]]:
        """Exactly ``n`` datagrams (in arrival order)."""
        deadline = time.monotonic() + timeout_s
        out = []
        while len(out) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"{len(out)} of {n} datagrams arrived within {timeout_s} s")
            out.append(self.recv(left))
        return out

    def drain(self) -> list[bytes]:
        """Everything already queued, without waiting."""
        self.sock.setblocking(False)
        out = []
        try:
            while True:
                out.append(self.sock.recvfrom(65535)[0])
        except BlockingIOError:
            pass
        finally:
            self.sock.setblocking(True)
        return out

    def close(self) -> None:
        self.sock.close()


class Frames:
    """MAVLink 2 frames from one system (pymavlink encoder with its own sequence)."""

    def __init__(self, sysid: int = 1, compid: int = 1) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)

    def heartbeat(self, custom_mode: int = 0) -> bytes:
        return mavlink2.MAVLink_heartbeat_message(2, 12, 1, custom_mode, 3, 3).pack(self.mav)

    def attitude(self, time_boot_ms: int) -> bytes:
        return mavlink2.MAVLink_attitude_message(time_boot_ms, 0, 0, 0, 0, 0, 0).pack(self.mav)

    def sys_status(self) -> bytes:
        msg = mavlink2.MAVLink_sys_status_message(0, 0, 0, 500, 12000, -1, 90, 0, 0, 0, 0, 0, 0)
        return msg.pack(self.mav)

    def debug(self, value: int) -> bytes:
        """A numbered frame (DEBUG.ind = value % 256, value in DEBUG.value)."""
        return mavlink2.MAVLink_debug_message(0, value % 256, float(value)).pack(self.mav)

    def setpoint(self) -> bytes:
        msg = mavlink2.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, 0x09F8, 0, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0
        )
        return msg.pack(self.mav)


def parse(data: bytes) -> list[Any]:
    """Every CRC-valid message of a known type in ``data`` (a fresh pymavlink parser per call;
    pymavlink passes unknown message ids through unchecked, as UNKNOWN_<id>)."""
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    out = []
    for m in mav.parse_buffer(data) or []:
        if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN"):
            out.append(m)
    return out


def debug_values(datagrams: list[bytes]) -> list[int]:
    """The DEBUG values carried by datagrams, in order."""
    return [int(m.value) for d in datagrams for m in parse(d) if m.get_type() == "DEBUG"]


def pump(
    relay: Relay,
    link: str,
    sender: Peer,
    datagrams: list[bytes],
    direction: str = "to_gcs",
    batch: int = 50,
) -> None:
    """Send ``datagrams`` into ``link`` (``to_gcs``: at its listen port, as the vehicle;
    ``to_vehicle``: at its ground-station-side socket, as the GCS) in batches, waiting after each
    until the relay has read them all, so no socket buffer overflows."""
    if direction == "to_gcs":
        to = relay.listen_address(link)
    else:
        to = relay.gcs_side_address(link)
    assert to is not None

    def received(r: Relay) -> int:
        return getattr(r.counters()[link], direction).rx_datagrams

    sent = received(relay)
    for k in range(0, len(datagrams), batch):
        chunk = datagrams[k : k + batch]
        for d in chunk:
            sender.send(d, to)
        sent += len(chunk)
        assert relay.wait_for(lambda r, n=sent: received(r) >= n, 5.0), "relay did not read"

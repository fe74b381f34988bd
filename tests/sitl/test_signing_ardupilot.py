"""MAVLink 2 signing against real ArduPilot Copter SITL: the ground station's signing is what
ArduPilot accepts, and what it rejects is what the ground station's own receive path rejects.

ArduPilot installs a key with SETUP_SIGNING and then checks every other channel; its channel 0
(SERIAL0, "assumed to be secure", USB on a real board) keeps accepting unsigned frames. So the key
goes in over SERIAL0 and the matrix is measured on SERIAL1 / SERIAL2 (TCP 5762 / 5763).
"""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from fcdapf_mav.gcs.clock import FleetClock
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import LinkConfig
from fcdapf_mav.gcs.links.pymavlink_link import PymavlinkLink
from fcdapf_mav.gcs.signing import Signing, key_from_text

from .real_sitl import booted

pytestmark = pytest.mark.sitl

KEY = key_from_text("fcdapf signing test")
HOME = (47.397742, 8.545594, 488.0)
MAV_CMD_REQUEST_MESSAGE = 512
MSG_AUTOPILOT_VERSION = 148


class TcpClient:
    """A bare MAVLink 2 client on one ArduPilot TCP port, with its own encoder."""

    def __init__(self, port: int, mav: object) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        self.sock.settimeout(0.05)
        self.mav = mav
        self.parser = codec.new_mavlink(0, 0)
        self.frames: list[object] = []

    def send(self, msg: object) -> bytes:
        buf = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendall(buf)
        return buf

    def acks(self, command: int, wait_s: float) -> list[int]:
        """MAV_RESULTs of COMMAND_ACKs for ``command`` received within ``wait_s`` wall seconds."""
        out, end = [], time.monotonic() + wait_s
        while time.monotonic() < end:
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            for m in self.parser.parse_buffer(data) or []:
                if m.get_type() == "BAD_DATA":
                    continue
                self.frames.append(m)
                if m.get_type() == "COMMAND_ACK" and m.command == command:
                    out.append(int(m.result))
        return out

    def close(self) -> None:
        self.sock.close()


def request(mav: object, confirmation: int = 0) -> object:
    return codec.command_long(
        mav, 1, MAV_CMD_REQUEST_MESSAGE, (float(MSG_AUTOPILOT_VERSION),), confirmation
    )


def test_ardupilot_signing_matrix(sitl_directory: Path, tmp_path: Path):
    with booted(sitl_directory, "ardupilot", [HOME], 10.0, tmp_path / "state", 60.0):
        fleet = FleetClock(10.0)
        # the key goes in over SERIAL0 (udpin 14550), which stays open to unsigned frames
        cfg0 = LinkConfig(name="serial0", connection="udpin:127.0.0.1:14550", sysid=1)
        setup = PymavlinkLink(cfg0, fleet.vehicle_clock())
        setup.start()
        try:
            setup.wait_heartbeat(20.0)
            ts = int((time.time() - codec.SIGNING_EPOCH_UNIX_S) * 1e5)
            setup._send(setup._mav.setup_signing_encode(1, 1, KEY, ts))
            # SERIAL0 accepts unsigned frames even with a key installed
            assert setup.command(MAV_CMD_REQUEST_MESSAGE, (float(MSG_AUTOPILOT_VERSION),)) == 0
        finally:
            setup.stop()

        signing = Signing(KEY, link_id=3, source="test key")
        good = TcpClient(5762, codec.new_mavlink(255, 190, signing))
        unsigned = TcpClient(5763, codec.new_mavlink(254, 190))
        try:
            results = {}
            replay = good.send(request(good.mav))
            results["signed, right key"] = good.acks(MAV_CMD_REQUEST_MESSAGE, 1.5)
            good.sock.sendall(replay)  # the very same frame again: an old timestamp
            results["replayed"] = good.acks(MAV_CMD_REQUEST_MESSAGE, 1.5)
            wrong = codec.new_mavlink(255, 190, Signing(key_from_text("another key"), 3))
            good.mav, right = wrong, good.mav
            good.send(request(good.mav))
            results["signed, wrong key"] = good.acks(MAV_CMD_REQUEST_MESSAGE, 1.5)
            good.mav = right
            unsigned.send(request(unsigned.mav))
            results["unsigned"] = unsigned.acks(MAV_CMD_REQUEST_MESSAGE, 1.5)
            # what ArduPilot sends on a signing channel is signed, and verifies with the key
            signed_rx = [m for m in good.frames if m.get_srcSystem() == 1]
        finally:
            good.close()
            unsigned.close()
    assert results == {
        "signed, right key": [0],
        "replayed": [],
        "signed, wrong key": [],
        "unsigned": [],
    }, results
    assert signed_rx and all(m.get_msgbuf()[2] & 0x01 for m in signed_rx)
    # the ground station's receive path verifies ArduPilot's signatures with the same key
    check = codec.new_mavlink(0, 0, Signing(KEY), verify=True)
    verified = 0
    for m in signed_rx[:50]:
        check.decode(bytearray(m.get_msgbuf()))
        verified += 1
    assert verified == min(50, len(signed_rx))

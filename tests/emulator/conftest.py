"""Shared helpers for the emulator tests: a small pymavlink client that waits on messages."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import pytest

# pymavlink picks MAVLink 1 unless told (it would switch on the first v2 packet anyway); signing
# needs v2 from the first packet.
os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil

mavutil.set_dialect(mavutil.current_dialect)  # in case pymavlink was imported before

NAN = math.nan


class Client:
    """A pymavlink GCS (system 255) talking to one emulated vehicle."""

    def __init__(self, conn_str: str, target: int = 1, source_system: int = 255) -> None:
        self.conn = mavutil.mavlink_connection(conn_str, source_system=source_system)
        self.target = target

    def close(self) -> None:
        self.conn.close()

    @property
    def mav(self) -> Any:
        return self.conn.mav

    def recv(
        self,
        mtype: str | list[str],
        timeout: float = 5.0,
        cond: Callable[[Any], bool] | None = None,
    ) -> Any:
        """Next message of ``mtype`` from our target satisfying ``cond``; fails on timeout."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.conn.recv_match(type=mtype, blocking=True, timeout=0.2)
            if m is None or m.get_srcSystem() != self.target:
                continue
            if cond is None or cond(m):
                return m
        raise AssertionError(f"no {mtype} from system {self.target} within {timeout} s")

    def drain(self) -> int:
        """Read and drop everything already received (keeps the socket buffer from overflowing
        while a test streams without reading)."""
        n = 0
        while self.conn.recv_match(blocking=False) is not None:
            n += 1
        return n

    def heartbeat(self, timeout: float = 5.0, cond: Callable[[Any], bool] | None = None) -> Any:
        return self.recv("HEARTBEAT", timeout, cond)

    def command(self, command: int, *params: float, target: int | None = None) -> int:
        """COMMAND_LONG and its COMMAND_ACK result."""
        p = [*params] + [0.0] * (7 - len(params))
        tgt = self.target if target is None else target
        self.mav.command_long_send(tgt, 1, command, 0, *p)
        ack = self.recv("COMMAND_ACK", 5.0, lambda m: m.command == command)
        return int(ack.result)

    def command_with(self, command: int, reply: str, *params: float) -> tuple[int, Any]:
        """COMMAND_LONG; its ack result and the ``reply`` message it triggers (either order)."""
        p = [*params] + [0.0] * (7 - len(params))
        self.mav.command_long_send(self.target, 1, command, 0, *p)
        result, msg = None, None
        deadline = time.monotonic() + 5.0
        while (result is None or msg is None) and time.monotonic() < deadline:
            m = self.conn.recv_match(type=["COMMAND_ACK", reply], blocking=True, timeout=0.2)
            if m is None or m.get_srcSystem() != self.target:
                continue
            if m.get_type() == "COMMAND_ACK" and m.command == command:
                result = int(m.result)
            elif m.get_type() == reply:
                msg = m
        assert result is not None and msg is not None, f"command {command}: {result}, {msg}"
        return result, msg

    def command_int(self, command: int, frame: int, *params: float) -> int:
        p = [*params] + [0.0] * (7 - len(params))
        self.mav.command_int_send(
            self.target, 1, frame, command, 0, 0, p[0], p[1], p[2], p[3], int(p[4]), int(p[5]), p[6]
        )
        ack = self.recv("COMMAND_ACK", 5.0, lambda m: m.command == command)
        return int(ack.result)

    def request_streams(self, hz: float = 10.0) -> None:
        """REQUEST_DATA_STREAM ALL: ArduPilot sends nothing but HEARTBEAT until asked."""
        self.mav.request_data_stream_send(self.target, 1, 0, int(hz), 1)

    def wait_ready(self, timeout: float = 10.0) -> None:
        """Until SYS_STATUS reports the pre-arm check healthy."""
        self.recv("SYS_STATUS", timeout, lambda m: m.onboard_control_sensors_health & 0x10000000)

    def set_mode_px4(self, main: int, sub: int = 0) -> int:
        return self.command(176, 1, main, sub)

    def position_target(
        self, x: float, y: float, z: float, type_mask: int = 0x09F8, frame: int = 1, **kw: float
    ) -> None:
        self.mav.set_position_target_local_ned_send(
            0,
            self.target,
            1,
            frame,
            type_mask,
            x,
            y,
            z,
            kw.get("vx", 0.0),
            kw.get("vy", 0.0),
            kw.get("vz", 0.0),
            0.0,
            0.0,
            0.0,
            kw.get("yaw", 0.0),
            kw.get("yaw_rate", 0.0),
        )

    def local_position(self, timeout: float = 5.0) -> Any:
        return self.recv("LOCAL_POSITION_NED", timeout)


@pytest.fixture
def client_factory() -> Any:
    """``client_factory(conn_str, target=1)``: clients closed at teardown."""
    clients: list[Client] = []

    def make(conn_str: str, target: int = 1, source_system: int = 255) -> Client:
        c = Client(conn_str, target, source_system)
        clients.append(c)
        return c

    yield make
    for c in clients:
        c.close()

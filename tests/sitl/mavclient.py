"""A scripted pymavlink ground station for the conformance sequences, on vehicle time.

The same script runs against real SITL and the emulator, whose vehicle/wall ratios differ a
little (PX4 SIH achieves less than asked; the emulator may lag). So every wait and every stream
period here is in *vehicle* seconds, read from ``time_boot_ms`` of what the vehicle sends (or
counted in 1 Hz HEARTBEATs while nothing else arrives, as from ArduPilot before it is asked);
a wall-clock backstop ends a wait on a vehicle that stopped talking.
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # signing and MAVLink 2 framing from the first packet

from pymavlink import mavutil

mavutil.set_dialect(mavutil.current_dialect)

GCS_SYSID = 255
GCS_COMPID = 190
MIN_RATIO = 2.0
"""Slowest vehicle/wall ratio the wall backstops allow for (the runs aim at about 10)."""
COMMAND_TRIES = 3
"""A command without an ack is sent again, as MAVSDK and QGroundControl do."""
RCVBUF_BYTES = 4 << 20
Msg = Any


class NoReply(AssertionError):
    """The vehicle did not send what a step waited for (vehicle and wall time are in the text)."""


class VehicleClient:
    """One pymavlink connection to one vehicle (system ``sysid``, component 1)."""

    def __init__(self, conn_str: str, sysid: int = 1) -> None:
        self.conn = mavutil.mavlink_connection(
            conn_str, source_system=GCS_SYSID, source_component=GCS_COMPID
        )
        self.sysid = sysid
        sock = getattr(self.conn, "port", None)
        if isinstance(sock, socket.socket):  # PX4 streams ~2500 messages per wall s at 10x
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        self.vt_s = 0.0
        """Latest vehicle time seen (s)."""
        self._boot_time_seen = False
        self._timed_since_heartbeat = False
        self._heartbeats = 0
        self.last: dict[str, Msg] = {}
        self.counts: Counter[str] = Counter()
        """Messages received from the vehicle since ``mark()``, by type."""
        self.log: list[tuple[float, Msg]] = []
        """(vehicle time, message) of every message from the vehicle since ``mark()``."""
        self.keep_log = False
        self.retries = 0
        """Commands sent again for want of an ack (a lossy or overloaded link)."""

    def close(self) -> None:
        self.conn.close()

    @property
    def synced(self) -> bool:
        """Whether a message has told the vehicle time yet."""
        return self._boot_time_seen or self._heartbeats > 0

    @property
    def mav(self) -> Any:
        return self.conn.mav

    # --- receiving ---------------------------------------------------------------------------
    def pump(self, wall_timeout_s: float = 0.05) -> Msg | None:
        """Receive one message from the vehicle (None on timeout); track vehicle time."""
        m = self.conn.recv_match(blocking=True, timeout=wall_timeout_s)
        if m is None or m.get_srcSystem() != self.sysid or m.get_srcComponent() != 1:
            return None
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            return None
        if hasattr(m, "time_boot_ms") and m.time_boot_ms > 0:
            self._boot_time_seen = True
            self._timed_since_heartbeat = True
            self.vt_s = max(self.vt_s, m.time_boot_ms / 1000.0)
        elif mtype == "HEARTBEAT":
            self._heartbeats += 1
            if not self._timed_since_heartbeat:  # nothing else tells the time: 1 Hz beats do
                self.vt_s += 1.0
            self._timed_since_heartbeat = False
        self.last[mtype] = m
        self.counts[mtype] += 1
        if self.keep_log:
            self.log.append((self.vt_s, m))
        return m

    def mark(self, keep_log: bool = False) -> None:
        """Start counting (and, with ``keep_log``, logging) received messages afresh."""
        self.counts = Counter()
        self.log = []
        self.keep_log = keep_log

    def wait(
        self,
        pred: Callable[[Msg], bool],
        vehicle_s: float,
        what: str,
        every: tuple[float, Callable[[], None]] | None = None,
        fail: bool = True,
    ) -> Msg | None:
        """Receive until ``pred(msg)`` holds, for at most ``vehicle_s`` vehicle seconds; while
        waiting call ``every[1]()`` every ``every[0]`` vehicle seconds (a setpoint stream).
        Raises ``NoReply`` (or returns None with ``fail=False``) on timeout."""
        t0 = self.vt_s if self.synced else None  # vehicle time is known after one message
        wall_end = time.monotonic() + vehicle_s / MIN_RATIO + 5.0
        next_send = self.vt_s
        while True:
            if every is not None and self.vt_s >= next_send:
                every[1]()
                next_send = max(next_send + every[0], self.vt_s)
            m = self.pump()
            if t0 is None and self.synced:
                t0 = next_send = self.vt_s
            if m is not None and pred(m):
                return m
            late = t0 is not None and self.vt_s - t0 > vehicle_s
            if late or time.monotonic() > wall_end:
                if fail:
                    raise NoReply(f"{what}: not within {vehicle_s} s (vehicle t = {self.vt_s:.2f})")
                return None

    def recv(
        self,
        mtype: str,
        vehicle_s: float = 3.0,
        cond: Callable[[Msg], bool] | None = None,
        **kw: Any,
    ) -> Msg | None:
        """The next ``mtype`` message (satisfying ``cond``) within ``vehicle_s``."""
        return self.wait(
            lambda m: m.get_type() == mtype and (cond is None or cond(m)),
            vehicle_s,
            f"{mtype}",
            **kw,
        )

    def idle(self, vehicle_s: float, every: tuple[float, Callable[[], None]] | None = None) -> None:
        """Keep receiving (and streaming, with ``every``) for ``vehicle_s`` vehicle seconds."""
        self.wait(lambda m: False, vehicle_s, "idle", every=every, fail=False)

    # --- commands ------------------------------------------------------------------------------
    def command(
        self,
        command: int,
        *params: float,
        vehicle_s: float = 3.0,
        every: tuple[float, Callable[[], None]] | None = None,
    ) -> int | None:
        """COMMAND_LONG to the vehicle; the COMMAND_ACK result (None: no ack)."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        for attempt in range(COMMAND_TRIES):
            self.mav.command_long_send(self.sysid, 1, command, attempt, *p)
            ack = self.wait(
                lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                vehicle_s,
                f"COMMAND_ACK({command})",
                every=every,
                fail=False,
            )
            if ack is not None:
                if attempt:
                    self._swallow_late_acks(command)
                return int(ack.result)
        return None

    def _swallow_late_acks(self, command: int) -> None:
        """After a retry, the first try's ack may still come: drop it so that it cannot pass
        for the answer to the next command of the same id."""
        self.retries += 1
        self.wait(
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
            2.0,
            "late ack",
            fail=False,
        )

    def command_int(
        self, command: int, frame: int, *params: float, vehicle_s: float = 3.0
    ) -> int | None:
        """COMMAND_INT (params 1-4, x, y as int, z); the COMMAND_ACK result (None: no ack)."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        for attempt in range(COMMAND_TRIES):
            self.mav.command_int_send(
                self.sysid,
                1,
                frame,
                command,
                0,
                0,
                p[0],
                p[1],
                p[2],
                p[3],
                int(p[4]),
                int(p[5]),
                p[6],
            )
            ack = self.recv("COMMAND_ACK", vehicle_s, lambda m: m.command == command, fail=False)
            if ack is not None:
                if attempt:
                    self._swallow_late_acks(command)
                return int(ack.result)
        return None

    def heartbeat(
        self, vehicle_s: float = 3.0, cond: Callable[[Msg], bool] | None = None, **kw: Any
    ) -> Msg:
        """The next HEARTBEAT (satisfying ``cond``); None only with ``fail=False``."""
        return self.recv("HEARTBEAT", vehicle_s, cond, **kw)

    def send_heartbeat(self) -> None:
        """A GCS heartbeat (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID)."""
        self.mav.heartbeat_send(6, 8, 0, 0, 0)

    def position_target(
        self,
        type_mask: int,
        frame: int = 1,
        pos: tuple = (0, 0, 0),
        vel: tuple = (0, 0, 0),
        acc: tuple = (0, 0, 0),
        yaw: float = 0.0,
        yaw_rate: float = 0.0,
    ) -> None:
        """One SET_POSITION_TARGET_LOCAL_NED."""
        self.mav.set_position_target_local_ned_send(
            int(self.vt_s * 1000) & 0xFFFFFFFF,
            self.sysid,
            1,
            frame,
            type_mask,
            *(float(v) for v in pos),
            *(float(v) for v in vel),
            *(float(v) for v in acc),
            float(yaw),
            float(yaw_rate),
        )

    def param_read(self, name: str, vehicle_s: float = 3.0) -> Msg | None:
        """PARAM_REQUEST_READ by name; the PARAM_VALUE (None: none after the retries)."""
        for _ in range(COMMAND_TRIES):
            self.mav.param_request_read_send(self.sysid, 1, name.encode(), -1)
            m = self.recv("PARAM_VALUE", vehicle_s, lambda m: m.param_id == name, fail=False)
            if m is not None:
                return m
        return None

    def param_set(self, name: str, value: float, ptype: int, vehicle_s: float = 3.0) -> Msg | None:
        """PARAM_SET; the echoed PARAM_VALUE (None: none after the retries)."""
        for _ in range(COMMAND_TRIES):
            self.mav.param_set_send(self.sysid, 1, name.encode(), float(value), ptype)
            m = self.recv("PARAM_VALUE", vehicle_s, lambda m: m.param_id == name, fail=False)
            if m is not None:
                return m
        return None

    def position(self) -> tuple[float, float, float]:
        """Latest LOCAL_POSITION_NED (m)."""
        m = self.last.get("LOCAL_POSITION_NED")
        if m is None:
            m = self.recv("LOCAL_POSITION_NED", 3.0)
        return float(m.x), float(m.y), float(m.z)

    def yaw(self) -> float:
        """Latest ATTITUDE yaw (rad)."""
        m = self.last.get("ATTITUDE")
        if m is None:
            m = self.recv("ATTITUDE", 3.0)
        return float(m.yaw)


def angle_diff(a: float, b: float) -> float:
    """a - b wrapped to (-pi, pi]."""
    return (a - b + math.pi) % (2 * math.pi) - math.pi


__all__ = ["GCS_COMPID", "GCS_SYSID", "NoReply", "VehicleClient", "angle_diff"]

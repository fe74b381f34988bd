"""What both backends share: a pymavlink transport and the link thread that serves it.

:class:`LinkThread` owns the transport (``mavutil.mavlink_connection``: UDP in/out, TCP, serial),
the link thread and its vehicle-time schedule (GCS heartbeat at ``heartbeat_hz``, link-loss check,
the latest setpoint re-sent at ``setpoint_hz``), the receive path (every packet parsed, logged to
the ``.tlog`` and tapped for link facts: sysid, sequence gaps, ``time_boot_ms``, ADSB traffic), and
the condition variable every wait of the link blocks on. A backend implements the hooks:
:meth:`LinkThread._send_heartbeat`, :meth:`LinkThread._handle` (one received message) and
:meth:`LinkThread._emit_setpoint` (send the latest setpoint now).
"""

from __future__ import annotations

import logging
import math
import select
import threading
from collections.abc import Callable
from typing import Any

from fcdapf_mav.gcs.clock import Clock, TelemetryClock, wait_until, wall_wait_s
from fcdapf_mav.gcs.errors import LinkError, VehicleTimeout
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.telemetry import VehicleState
from fcdapf_mav.logs.mavmodes import MAV_TYPE_GCS
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

PUSH_SLACK = 1.25
"""After a pushed setpoint the stream waits this many periods before re-sending on its own."""
TIME_STAMPED = ("LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS")


class LinkThread:
    """The transport, link thread, schedule, state and waits of one vehicle link.

    Subclasses set ``self._rx`` (the MAVLink instance that parses received bytes) and implement
    :meth:`_send_heartbeat`, :meth:`_handle` and :meth:`_emit_setpoint`.
    """

    def __init__(
        self,
        config: LinkConfig,
        clock: Clock,
        tlog: TlogWriter | None = None,
        guard: SetpointGuard | None = None,
    ) -> None:
        self.config = config
        self.clock = clock
        self.tlog = tlog
        self.guard = guard or SetpointGuard()
        self.frame_offset_ne_m = config.frame_offset_ne_m
        self._rx: Any = None
        self._conn: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._halt = threading.Event()
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._state = VehicleState(name=config.name, sysid=config.sysid or 0)
        self._sysid: int | None = config.sysid
        self._setpoint: Setpoint | None = None
        self._streaming = False
        self._sp_lock = threading.Lock()
        self._next_sp_s = -math.inf
        self._traffic: dict[int, tuple[float, float, float, float]] = {}
        self._seq: dict[tuple[int, int], int] = {}
        self.setpoints_sent = 0
        self.setpoints_refused = 0
        self.last_refusal = ""
        self.setpoint_times_s: list[float] = []
        self.setpoint_wall_s: list[float] = []
        self.record_setpoint_times = False

    # ----------------------------------------------------------------- hooks
    def _send_heartbeat(self) -> None:
        """Send one GCS HEARTBEAT (called by the link thread at ``heartbeat_hz``)."""
        raise NotImplementedError

    def _handle(self, msg: Any, now: float) -> None:
        """Fold one received (and already logged) message into the link."""
        raise NotImplementedError

    def _emit_setpoint(self, now: float) -> None:
        """Send the latest setpoint now."""
        raise NotImplementedError

    def _next_deadline(self, now: float, period: float, pushed: bool) -> float:
        """When the stream re-sends on its own after a setpoint went out at ``now``."""
        return now + period * (PUSH_SLACK if pushed else 1.0)

    # ----------------------------------------------------------------- lifecycle
    def _open(self, dev: str, **kwargs: Any) -> Any:
        """Open the pymavlink transport ``dev`` (``PATH,BAUD`` for serial)."""
        from pymavlink import mavutil

        try:
            if "," in dev and not dev.startswith(("udp", "tcp")):
                path, baud = dev.split(",", 1)
                return mavutil.mavlink_connection(path, baud=int(baud), **kwargs)
            return mavutil.mavlink_connection(dev, **kwargs)
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {dev!r}: {exc}", self.config.name) from exc

    def _start_thread(self, name: str) -> None:
        self._stop.clear()
        self._halt.clear()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _stop_thread(self) -> None:
        """Stop the link thread (and every wait) and join it."""
        self._stop.set()
        self._halt.set()
        t, self._thread = self._thread, None
        if t is not None:
            t.join(timeout=2.0)

    def interrupt(self) -> None:
        """Make every wait of this link return at once (orderly stop); see clear_interrupt."""
        self._halt.set()
        with self._cond:
            self._cond.notify_all()

    def clear_interrupt(self) -> None:
        """Allow waits again (the failsafe sequence after an interrupt)."""
        if not self._stop.is_set():
            self._halt.clear()

    # ----------------------------------------------------------------- link thread
    def _run(self) -> None:
        period_hb = 1.0 / self.config.heartbeat_hz
        next_hb = self.clock.now_s()
        fd = getattr(self._conn, "fd", None)
        while not self._stop.is_set():
            now = self.clock.now_s()
            try:
                if now >= next_hb:
                    self._send_heartbeat()
                    next_hb = max(next_hb + period_hb, now)
                    self._check_link(now)
                if self._streaming and now >= self._next_sp_s:
                    self._stream_setpoint(now, pushed=False)
                due = min(next_hb, self._next_sp_s) if self._streaming else next_hb
                wait = wall_wait_s(self.clock, due - self.clock.now_s(), cap_s=0.02)
                if fd is not None:
                    readable, _, _ = select.select([fd], [], [], wait)
                    if readable:
                        self._receive()
                else:
                    self._receive()
                    self._stop.wait(min(wait, 0.002))
            except OSError as exc:
                if self._stop.is_set():
                    break
                logger.warning("%s: link I/O error: %s", self.config.name, exc)
                self._stop.wait(0.05)
            except Exception:  # keep the link alive whatever one message does
                logger.exception("%s: link thread error", self.config.name)
                self._stop.wait(0.05)

    def _receive(self) -> bytes | None:
        """Read what the transport has, log and handle each message; return the raw bytes."""
        conn = self._conn
        if conn is None:
            return None
        data = conn.recv(65535)
        if not data:
            return None
        if isinstance(data, str):
            data = data.encode("latin-1")
        msgs = self._rx.parse_buffer(data) or []
        now = self.clock.now_s()
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                continue
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf(), now)
            self._handle(msg, now)
        return data

    def _tap(self, msg: Any, now: float) -> int | None:
        """Link facts of one received message; the packets lost before it, or None to drop it.

        Records ADSB_VEHICLE traffic (then drops it), takes the sysid from the first autopilot
        heartbeat, drops other systems, counts sequence gaps and feeds ``time_boot_ms`` to a
        :class:`~fcdapf_mav.gcs.clock.TelemetryClock`.
        """
        mtype = msg.get_type()
        src = msg.get_srcSystem()
        if mtype == "ADSB_VEHICLE":
            self._traffic[msg.ICAO_address] = (
                now,
                msg.lat * 1e-7,
                msg.lon * 1e-7,
                msg.altitude * 1e-3,
            )
            return None
        if self._sysid is None:
            if mtype == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.type != MAV_TYPE_GCS:
                self._sysid = src
            else:
                return None
        if src != self._sysid:
            return None
        key = (src, msg.get_srcComponent())
        seq = msg.get_seq()
        lost = 0
        if key in self._seq:
            gap = (seq - self._seq[key] - 1) % 256
            lost = gap if gap < 128 else 0
        self._seq[key] = seq
        if mtype in TIME_STAMPED and isinstance(self.clock, TelemetryClock):
            tb = getattr(msg, "time_boot_ms", None)
            if tb is not None:
                self.clock.observe(self.config.name, tb)
        return lost

    def _check_link(self, now: float) -> None:
        s = self._state
        if s.heartbeats and s.link_ok and now - s.heartbeat_t_s > self.config.link_loss_s:
            self._update(link_ok=False)
            logger.warning(
                "%s: link lost (no heartbeat for %.1f s)", self.config.name, now - s.heartbeat_t_s
            )

    def _update(self, **changes: Any) -> None:
        with self._cond:
            self._state = self._state.with_(**changes)
            self._cond.notify_all()

    # ----------------------------------------------------------------- setpoint stream
    def _stream_setpoint(self, now: float, pushed: bool) -> None:
        """Send the latest setpoint and re-arm the stream's deadline (see :meth:`set_setpoint`)."""
        with self._sp_lock:
            self._emit_setpoint(now)
            period = 1.0 / self.config.setpoint_hz
            self._next_sp_s = self._next_deadline(now, period, pushed)

    def set_setpoint(self, sp: Setpoint) -> str:
        """Replace the streamed setpoint unless the guard refuses it (then keep the old one).

        While streaming, the new setpoint is also sent at once (no wait for the next stream slot,
        so the vehicle acts on a plan without up to one period of delay) and the stream's next
        deadline moves to ``PUSH_SLACK`` periods later: a planner pushing at the stream rate is
        never preceded by a duplicate, and if it stalls the link thread re-sends the latest
        setpoint on its own.
        """
        why = self.guard.check(sp.pos_ned_m)
        if why:
            self.setpoints_refused += 1
            self.last_refusal = why
            logger.warning("%s: setpoint refused: %s", self.config.name, why)
            return why
        self._setpoint = sp
        if self._streaming and self._conn is not None:
            self._stream_setpoint(self.clock.now_s(), pushed=True)
        return ""

    @property
    def streaming(self) -> bool:
        """True while the link thread streams setpoints."""
        return self._streaming

    # ----------------------------------------------------------------- state and waits
    def state(self) -> VehicleState:
        """Latest snapshot."""
        return self._state

    def traffic(self) -> dict[int, tuple[float, float, float, float]]:
        """ADSB_VEHICLE traffic heard on this link."""
        return dict(self._traffic)

    def _wait(self, what: str, pred: Callable[[], bool], timeout_s: float) -> None:
        if not wait_until(self.clock, pred, timeout_s, self._cond, self._halt):
            if self._halt.is_set():
                raise LinkError(f"interrupted while waiting for {what}", self.config.name)
            raise VehicleTimeout(self.config.name, what, timeout_s, self._state.describe())

    def _wait_first_heartbeat(self, timeout_s: float) -> None:
        self._wait(
            "a heartbeat from the autopilot (component 1)",
            lambda: self._state.heartbeats > 0,
            timeout_s,
        )

    def _wait_armable(self, reason_of: Callable[[], str], timeout_s: float) -> None:
        """Wait until ``reason_of()`` is empty; the timeout names the last reason."""
        reason = [""]

        def ok() -> bool:
            reason[0] = reason_of()
            return not reason[0]

        try:
            self._wait("the vehicle to become armable", ok, timeout_s)
        except VehicleTimeout as exc:
            raise VehicleTimeout(
                self.config.name,
                f"the vehicle to become armable ({reason[0]})",
                timeout_s,
                self._state.describe(),
            ) from exc

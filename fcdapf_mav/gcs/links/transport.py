"""What both backends share: the link thread that serves a vehicle's link, on its :class:`LinkIO`.

:class:`LinkThread` adds to the link's I/O (:mod:`.link_io`: transport, receive path, state,
``.tlog``, waits) the link thread and its schedule in the link's own vehicle time: GCS heartbeat
at ``heartbeat_hz``, the link-loss check, and the latest setpoint re-sent at ``setpoint_hz``
(pushed at once when the planner sets one, and when the vehicle is heard again after a gap).
Under the lockstep clock (:mod:`fcdapf_mav.gcs.lockstep`) the thread is a party of the driver and
is woken through a socket pair. A backend implements the hooks
:meth:`LinkThread._send_heartbeat`, :meth:`LinkIO._handle` (one received message) and
:meth:`LinkThread._emit_setpoint`.
"""

from __future__ import annotations

import logging
import math
import select
import socket
import threading
from typing import Any

from fcdapf_mav.gcs.clock import Clock, wall_wait_s
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.link_io import LinkIO
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

PUSH_SLACK = 1.25
"""After a pushed setpoint the stream waits this many periods before re-sending on its own."""
LINK_CHECK_HZ = 10.0
"""Link-loss checks per second of vehicle time (detection within 0.1 s of ``link_loss_s``)."""
RESUME_AFTER_S = 0.5
"""A vehicle heard again after this much silence (vehicle s) gets the latest setpoint at once:
its offboard timer has been running towards its limit (PX4 COM_OF_LOSS_T, 1 s). Shorter gaps
are the stream's ordinary jitter and leave it alone."""
NO_FD_POLL_WALL_S = 0.002
"""Transport without a file descriptor yet (TCP not connected): wall seconds between polls."""
DUE_SLACK_S = 1e-6
"""A schedule slot this close (vehicle s) counts as due (the lockstep driver's tolerance)."""
LINK_BACKSTOP_WALL_S = 1.0
"""Lockstep: wall seconds a waiting link thread sleeps at most without data or a wake-up."""


class LinkThread(LinkIO):
    """The link thread, its schedule and the setpoint stream of one vehicle link.

    Subclasses implement :meth:`_send_heartbeat`, :meth:`_handle` and :meth:`_emit_setpoint`.
    """

    def __init__(
        self,
        config: LinkConfig,
        clock: Clock,
        tlog: TlogWriter | None = None,
        guard: SetpointGuard | None = None,
    ) -> None:
        super().__init__(config, clock, tlog)
        self.guard = guard or SetpointGuard()
        self._thread: threading.Thread | None = None
        self._setpoint: Setpoint | None = None
        self._streaming = False
        self._sp_lock = threading.Lock()
        self._next_sp_s = -math.inf
        self.setpoints_sent = 0
        self.setpoints_refused = 0
        self.last_refusal = ""
        self.setpoint_times_s: list[float] = []
        self.setpoint_wall_s: list[float] = []
        self.record_setpoint_times = False
        self._party: Any = None
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None

    # ----------------------------------------------------------------- hooks
    def _send_heartbeat(self) -> None:
        """Send one GCS HEARTBEAT (called by the link thread at ``heartbeat_hz``)."""
        raise NotImplementedError

    def _emit_setpoint(self, now: float) -> None:
        """Send the latest setpoint now."""
        raise NotImplementedError

    def _next_deadline(self, now: float, period: float, pushed: bool) -> float:
        """When the stream re-sends on its own after a setpoint went out at ``now``.

        After a push: ``PUSH_SLACK`` periods later. A re-send keeps the stream's phase when the
        thread woke up a little late (the clock is read in ticks; a busy machine wakes threads
        late), so the average rate stays ``setpoint_hz``; more than a period late, it starts
        again from now.
        """
        if pushed:
            return now + PUSH_SLACK * period
        nxt = self._next_sp_s + period
        return nxt if nxt > now - period else now + period

    def _heard_again(self, now: float, silent_s: float) -> None:
        if self._streaming and silent_s > RESUME_AFTER_S:
            # the link is back after a gap: the vehicle's offboard timer has been running, so
            # the latest setpoint goes out now, not at the next stream slot
            self._stream_setpoint(now, pushed=False)

    # ----------------------------------------------------------------- link thread
    def _start_thread(self, name: str) -> None:
        self._stop.clear()
        self._halt.clear()
        enter = getattr(self.clock, "enter", None)
        if enter is not None:
            # lockstep (gcs.lockstep): the link thread is a party, busy from before it starts
            # until it waits; the driver wakes it through a socket pair at its next slot
            self._party = enter(name, is_link=True)
            self._wake_r, self._wake_w = socket.socketpair()
            self._wake_r.setblocking(False)
            self._wake_w.setblocking(False)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _stop_thread(self) -> None:
        """Stop the link thread (and every wait) and join it."""
        self._stop.set()
        self._halt.set()
        self._wake_link()
        t, self._thread = self._thread, None
        if t is not None and t is not threading.current_thread():
            t.join(timeout=2.0)
        for sock in (self._wake_r, self._wake_w):
            if sock is not None:
                sock.close()
        self._wake_r = self._wake_w = None

    def _wake_link(self) -> None:
        """Lockstep: end the link thread's ``select`` (its slot is due, or it stops)."""
        w = self._wake_w
        if w is not None:
            try:
                w.send(b"\x00")
            except OSError:  # a wake-up already pending, or closed while stopping
                pass

    def _drain_wake(self) -> None:
        r = self._wake_r
        try:
            while r is not None and r.recv(4096):
                pass
        except OSError:  # nothing left (non-blocking) or closed
            pass

    def _run(self) -> None:
        party = self._party
        if party is not None:
            self.clock.bind(party)
        try:
            self._serve()
        finally:
            if party is not None:
                self.clock.leave(party)

    def _serve(self) -> None:
        period_hb = 1.0 / self.config.heartbeat_hz
        period_check = 1.0 / LINK_CHECK_HZ
        next_hb = next_check = self.clock.now_s()
        link_wait = getattr(self.clock, "link_wait", None) if self._party is not None else None
        while not self._stop.is_set():
            # a slot within DUE_SLACK_S is due: a lockstep clock reads whole ticks, and a sum
            # of periods drifts from them by rounding
            now = self.clock.now_s()
            reached = now + DUE_SLACK_S
            try:
                if reached >= next_hb:
                    self._send_heartbeat()
                    next_hb = max(next_hb + period_hb, now)
                if reached >= next_check:
                    self._check_link(now)
                    next_check = max(next_check + period_check, now)
                if self._streaming and reached >= self._next_sp_s:
                    self._stream_setpoint(now, pushed=False)
                due = min(next_hb, next_check)
                if self._streaming:
                    due = min(due, self._next_sp_s)
                wait = wall_wait_s(self.clock, due - self.clock.now_s(), cap_s=0.02)
                t = self._transport
                fd = None if t is None else t.fileno()
                if fd is not None and link_wait is not None:
                    # lockstep: no timeout but the backstop; data or the driver wakes it
                    wake_r = self._wake_r
                    readable = link_wait(
                        due,
                        self._wake_link,
                        lambda fd=fd, wake_r=wake_r: select.select(
                            [fd, wake_r], [], [], LINK_BACKSTOP_WALL_S
                        )[0],
                    )
                    if wake_r in readable:
                        self._drain_wake()
                    if fd in readable:
                        self._receive()
                elif fd is not None:
                    readable, _, _ = select.select([fd], [], [], wait)
                    if readable:
                        self._receive()
                else:
                    self._receive()
                    self._stop.wait(min(wait, NO_FD_POLL_WALL_S))
            except (OSError, ValueError) as exc:  # ValueError: select on a closed fd
                if self._stop.is_set():
                    break
                logger.warning("%s: link I/O error: %s", self.config.name, exc)
                self._stop.wait(0.05)
            except Exception:  # keep the link alive whatever one message does
                logger.exception("%s: link thread error", self.config.name)
                self._stop.wait(0.05)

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
        if self._streaming and self._transport is not None:
            self._stream_setpoint(self.clock.now_s(), pushed=True)
        return ""

    @property
    def streaming(self) -> bool:
        """True while the link thread streams setpoints."""
        return self._streaming

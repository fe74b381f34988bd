"""What both backends share: a vehicle link's schedule and setpoint stream, on its :class:`LinkIO`.

:class:`LinkThread` adds to the link's I/O (:mod:`.link_io`: transport, receive path, state,
``.tlog``, waits) its schedule in the link's own vehicle time: GCS heartbeat at
``heartbeat_hz``, the link-loss check, and the latest setpoint re-sent at ``setpoint_hz``
(pushed at once when the planner sets one, and when the vehicle is heard again after a gap).
The thread that runs the schedule and reads the socket is the hub of the link's clock
(:mod:`.hub`: one thread for all the links on one clock). A backend implements the hooks
:meth:`LinkThread._send_heartbeat`, :meth:`LinkIO._handle` (one received message) and
:meth:`LinkThread._emit_setpoint`.
"""

from __future__ import annotations

import logging
import math
import threading

from fcdapf_mav.gcs.clock import Clock
from fcdapf_mav.gcs.links import hub
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.hub import DUE_SLACK_S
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
        self._setpoint: Setpoint | None = None
        self._stream_on = False
        self.due_s = -math.inf
        """When the next slot of this link's schedule is (clock s; ``_service`` sets it, and
        anything that adds a slot makes it now): the hub calls ``_service`` only then."""
        self._sp_lock = threading.Lock()
        self._next_sp_s = -math.inf
        self.setpoints_sent = 0
        self.setpoints_refused = 0
        self.last_refusal = ""
        self.setpoint_times_s: list[float] = []
        self.setpoint_wall_s: list[float] = []
        self.record_setpoint_times = False
        self._hub: hub.LinkHub | None = None
        self._next_hb: float | None = None
        self._next_check: float | None = None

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

    # ----------------------------------------------------------------- service
    def _start_service(self, name: str) -> None:
        """Serve this link from its clock's hub (:mod:`.hub`; ``name`` names a new hub)."""
        self._stop.clear()
        self._halt.clear()
        self._next_hb = self._next_check = None
        self.due_s = -math.inf
        self._hub = hub.join(self, name)

    def _stop_service(self) -> None:
        """Stop serving this link (and every wait of it); returns once the hub is out of it."""
        self._stop.set()
        self._halt.set()
        h, self._hub = self._hub, None
        if h is not None:
            h.remove(self)

    @property
    def hub(self) -> hub.LinkHub | None:
        """The hub serving this link (None: not started, or stopped)."""
        return self._hub

    @property
    def serving(self) -> bool:
        """True while a hub serves this link (between ``start`` and ``stop``)."""
        return self._hub is not None

    @property
    def stopping(self) -> bool:
        """True once the link is being stopped."""
        return self._stop.is_set()

    def link_fileno(self) -> int | None:
        """The transport's descriptor for the hub's ``poll`` (None: none yet, poll it)."""
        t = self._transport
        return None if t is None else t.fileno()

    def _service(self, now: float) -> float:
        """The slots due at ``now`` (heartbeat, link-loss check, setpoint re-send), called by the
        hub; returns when the next one is (clock time).

        A slot within ``DUE_SLACK_S`` is due: a lockstep clock reads whole ticks, and a sum of
        periods drifts from them by rounding."""
        reached = now + DUE_SLACK_S
        if self._next_hb is None or self._next_check is None:
            self._next_hb = self._next_check = now
        if reached >= self._next_hb:
            self._send_heartbeat()
            self._next_hb = max(self._next_hb + 1.0 / self.config.heartbeat_hz, now)
        if reached >= self._next_check:
            self._check_link(now)
            self._next_check = max(self._next_check + 1.0 / LINK_CHECK_HZ, now)
        if self._streaming and reached >= self._next_sp_s:
            self._stream_setpoint(now, pushed=False)
        due = min(self._next_hb, self._next_check)
        self.due_s = min(due, self._next_sp_s) if self._streaming else due
        return self.due_s

    @property
    def _streaming(self) -> bool:
        """Whether the schedule re-sends the latest setpoint (set by the backend's sequence)."""
        return self._stream_on

    @_streaming.setter
    def _streaming(self, on: bool) -> None:
        self._stream_on = on
        if on:
            self.due_s = -math.inf  # the stream's first slot may be due now

    # ----------------------------------------------------------------- setpoint stream
    def _stream_setpoint(self, now: float, pushed: bool) -> None:
        """Send the latest setpoint and re-arm the stream's deadline (see :meth:`set_setpoint`)."""
        with self._sp_lock:
            self._emit_setpoint(now)
            period = 1.0 / self.config.setpoint_hz
            self._next_sp_s = self._next_deadline(now, period, pushed)
            if self._streaming:
                self.due_s = min(self.due_s, self._next_sp_s)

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
        """True while the link's schedule streams setpoints."""
        return self._stream_on

"""What both backends share: the vehicle's transport and the link thread that serves it.

:class:`LinkThread` owns the transport (:mod:`.wire`: UDP in/out, TCP, serial) and its receive
path (:mod:`.receiver`: one parser per sender, only the vehicle's address and system id kept,
signatures checked), the link thread and its schedule in the link's own vehicle time (GCS
heartbeat at ``heartbeat_hz``, link-loss check, the latest setpoint re-sent at
``setpoint_hz``), the ``.tlog`` of every accepted frame, and the condition variable every wait
of the link blocks on. A backend implements the hooks :meth:`LinkThread._send_heartbeat`,
:meth:`LinkThread._handle` (one received message) and :meth:`LinkThread._emit_setpoint`.

Link loss is decided on evidence: any accepted frame from the vehicle counts as alive; the link
is lost after ``link_loss_s`` of the link's clock without one, and is back as soon as one
arrives (the runner decides what a loss means for the mission).
"""

from __future__ import annotations

import logging
import math
import select
import socket
import threading
from collections.abc import Callable
from typing import Any

from fcdapf_mav.gcs.clock import Clock, wait_until, wall_wait_s
from fcdapf_mav.gcs.errors import LinkError, VehicleTimeout
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.endpoint import EndpointError, parse_connection
from fcdapf_mav.gcs.links.receiver import RawFrame, Receiver, RxCounters
from fcdapf_mav.gcs.links.wire import Address, Transport, make_transport
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.telemetry import VehicleState
from fcdapf_mav.logs.tlog import TlogWriter

DECODED_IDS = frozenset(codec.message_id(name) for name in codec.DECODED)
"""Message ids the receive path decodes (the rest is logged and counted undecoded)."""

logger = logging.getLogger(__name__)

PUSH_SLACK = 1.25
"""After a pushed setpoint the stream waits this many periods before re-sending on its own."""
LINK_CHECK_HZ = 10.0
"""Link-loss checks per second of vehicle time (detection within 0.1 s of ``link_loss_s``)."""
HEARTBEAT_EVIDENCE_S = 5.0
"""Shortest wait (vehicle s) for a state only the 1 Hz heartbeat shows (armed, mode): five
heartbeats, so that 20 % loss misses it once in 3,000 tries (three heartbeats: once in 125)."""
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


class LinkThread:
    """The transport, link thread, schedule, state and waits of one vehicle link.

    Subclasses implement :meth:`_send_heartbeat`, :meth:`_handle` and :meth:`_emit_setpoint`.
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
        self._transport: Transport | None = None
        self._receiver: Receiver | None = None
        self._mav = codec.new_mavlink(config.gcs_sysid, config.gcs_compid, config.signing)
        """The link's encoder: our source ids, the sequence number and signing."""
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
        self._last_rx_s = -math.inf
        self.seen: dict[str, float] = {}
        """Message name -> vehicle time (s) it was first received."""
        self.link_losses = 0
        self.lost_at_s: float | None = None
        """Vehicle time (s) the link was last declared lost (None while it never was)."""
        self.setpoints_sent = 0
        self.setpoints_refused = 0
        self.last_refusal = ""
        self.setpoint_times_s: list[float] = []
        self.setpoint_wall_s: list[float] = []
        self.record_setpoint_times = False
        self.rx_bytes_handled = 0
        """Bytes read from the transport and handled (lockstep: compared with what the
        emulator sent)."""
        self.tx_bytes_sent = 0
        """Bytes the transport took (not dropped)."""
        self._party: Any = None
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None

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

    # ----------------------------------------------------------------- lifecycle
    def _open(self, connection: str) -> Transport:
        """Open the transport of ``connection`` and the receive path that serves it.

        Raises:
            LinkError: the string names no endpoint, or it cannot be opened
                (:class:`~fcdapf_mav.gcs.links.wire.PortInUse` for a port held elsewhere).
        """
        try:
            conn = parse_connection(connection)
        except EndpointError as exc:
            raise LinkError(str(exc), self.config.name) from exc
        transport = make_transport(conn, self.config.name)
        transport.open()
        signing = self.config.signing
        self._receiver = Receiver(
            lambda: codec.new_mavlink(0, 0, signing, verify=True),
            stream=transport.stream,
            sysid=self.config.sysid,
            on_lock=self._on_lock,
            signing=signing is not None,
            decode_ids=DECODED_IDS,
        )
        self._transport = transport
        return transport

    def open(self) -> None:
        """Bind or connect the transport without sending anything (idempotent); :meth:`start`
        does it too. The runner opens every link first, so a port in use stops the run before
        any vehicle hears from it."""
        if self._transport is None:
            self._open(self.config.connection)

    def _on_lock(self, address: Address) -> None:
        t = self._transport
        if t is not None:
            t.lock_peer(address)
        if isinstance(address, tuple):
            logger.info("%s: vehicle at %s:%d", self.config.name, address[0], address[1])

    def _close_transport(self) -> None:
        with self._send_lock:
            t, self._transport = self._transport, None
        if t is not None:
            try:
                t.close()
            except OSError:
                pass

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

    def _receive(self) -> list[Any]:
        """Read what the transport has; log and handle each accepted message; return them."""
        t, rx = self._transport, self._receiver
        if t is None or rx is None:
            return []
        accepted: list[Any] = []
        n_bytes = 0
        for address, data in t.read():
            n_bytes += len(data)
            accepted.extend(rx.feed(address, data))
        try:
            return self._handle_accepted(accepted)
        finally:
            self.rx_bytes_handled += n_bytes

    def _handle_accepted(self, accepted: list[Any]) -> list[Any]:
        """Log and handle the messages one read accepted; return them."""
        if not accepted:
            return accepted
        rx = self._receiver
        now = self.clock.now_s()
        silent_s = now - self._last_rx_s
        self._last_rx_s = now
        if self._streaming and silent_s > RESUME_AFTER_S:
            # the link is back after a gap: the vehicle's offboard timer has been running, so
            # the latest setpoint goes out now, not at the next stream slot
            self._stream_setpoint(now, pushed=False)
        if self._sysid is None:
            self._sysid = rx.sysid
        raw_packets = raw_lost = 0
        for msg in accepted:
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf(), now)
            if isinstance(msg, RawFrame):
                # logged and counted only: nothing of the vehicle state is in it
                raw_packets += 1
                raw_lost += self._tap(msg, now) or 0
            else:
                self._handle(msg, now)
        if raw_packets:
            with self._cond:
                s = self._state
                self._state = s.with_(packets=s.packets + raw_packets, lost=s.lost + raw_lost)
        if not self._state.link_ok:
            if self.lost_at_s is not None:
                logger.warning("%s: link back after %.1f s", self.config.name, now - self.lost_at_s)
            self._update(link_ok=True)
        return accepted

    def _tap(self, msg: Any, now: float) -> int | None:
        """Link facts of one received message; the packets lost before it, or None to drop it.

        Records ADSB_VEHICLE traffic (then drops it), the first time each message type arrives,
        sequence gaps, and feeds ``time_boot_ms`` to the link's clock.
        """
        mtype = msg.get_type()
        if mtype not in self.seen:
            self.seen[mtype] = now
        if mtype == "ADSB_VEHICLE":
            self._traffic[msg.ICAO_address] = (
                now,
                msg.lat * 1e-7,
                msg.lon * 1e-7,
                msg.altitude * 1e-3,
            )
            return None
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        lost = 0
        if key in self._seq:
            gap = (seq - self._seq[key] - 1) % 256
            lost = gap if gap < 128 else 0
        self._seq[key] = seq
        if mtype in codec.TIME_STAMPED:
            tb = getattr(msg, "time_boot_ms", None)
            if tb is not None:
                self.clock.observe(int(tb))
        return lost

    def _check_link(self, now: float) -> None:
        """Lost after ``link_loss_s`` without any accepted frame (the link's own time).

        Before calling a link lost, what is already waiting in the socket is read: a thread that
        got no CPU for a while (two cores shared with simulators, at speed-up 10 three vehicle
        seconds are 0.3 s of wall time) would otherwise see its own backlog as silence.
        """
        s = self._state
        if not s.link_ok or now - self._last_rx_s <= self.config.link_loss_s:
            return
        self._receive()
        now = self.clock.now_s()
        silent = now - self._last_rx_s
        if silent > self.config.link_loss_s:
            self.link_losses += 1
            self.lost_at_s = now
            self._update(link_ok=False)
            logger.warning("%s: link lost (nothing received for %.1f s)", self.config.name, silent)

    def _update(self, **changes: Any) -> None:
        with self._cond:
            self._state = self._state.with_(**changes)
            self._cond.notify_all()

    def _send(self, msg: Any, t_s: float | None = None, mav: Any = None) -> None:
        """Pack with ``mav`` (the backend's encoder), log and send ``msg`` (logged at vehicle
        time ``t_s``, default now); a link that is closed or has no peer yet drops it."""
        with self._send_lock:
            t = self._transport
            if t is None:
                return
            enc = mav if mav is not None else self._encoder()
            buf = bytes(msg.pack(enc))
            enc.seq = (enc.seq + 1) % 256  # pack() does not advance it (MAVLink.send would)
            self._write_logged(t, buf, [buf], t_s)

    def _write_logged(
        self, t: Transport, data: bytes, frames: list[bytes], t_s: float | None
    ) -> None:
        # logged first: the reply may be received (and logged) before write() returns
        if self.tlog is not None:
            now = self.clock.now_s() if t_s is None else t_s
            for f in frames:
                self.tlog.write(f, now)
        dropped = getattr(t, "tx_dropped", 0)
        t.write(data)
        if getattr(t, "tx_dropped", 0) == dropped:
            self.tx_bytes_sent += len(data)

    def _encoder(self) -> Any:
        """The MAVLink encoder of what this link sends itself (source ids, sequence, signing)."""
        return self._mav

    def land_now(self) -> None:
        """Send one MAV_CMD_NAV_LAND and return (no ack awaited): the last resort of a failsafe
        that may not wait."""
        if self._sysid is None:
            return
        nan = math.nan
        self._send(
            codec.command_long(
                self._encoder(),
                self._sysid,
                codec.MAV_CMD_NAV_LAND,
                (0.0, 0.0, 0.0, nan, nan, nan, nan),
                0,
            )
        )

    def rx_counters(self) -> RxCounters:
        """What the receive path saw and dropped."""
        return self._receiver.counters if self._receiver is not None else RxCounters()

    def link_hint(self) -> str:
        """Why commands may go unanswered, from what the receive path saw ('' if nothing)."""
        c = self.rx_counters()
        if c.signed_unverified and self.config.signing is None:
            return (
                "the vehicle signs its frames (MAVLink 2 signing) and this link has no key: "
                "set signing.key_file or signing.key_env in the mission"
            )
        if self.config.signing is not None and c.unsigned_rejected and not c.frames:
            return (
                f"this link signs but the vehicle's {c.unsigned_rejected} frames were unsigned: "
                "install the key on the vehicle (SETUP_SIGNING) or turn signing off"
            )
        if c.bad_signature and not c.frames:
            return (
                f"{c.bad_signature} frames failed the signature check: the vehicle uses "
                f"another key than {self.config.signing.source if self.config.signing else '?'}"
            )
        if c.before_lock and not c.frames and self.config.sysid is not None:
            return (
                f"frames arrived but no HEARTBEAT from system {self.config.sysid} component 1: "
                "check the vehicle's system id"
            )
        return ""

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
            last = self._state.describe()
            hint = self.link_hint()
            raise VehicleTimeout(
                self.config.name, what, timeout_s, f"{last}; {hint}" if hint else last
            )

    def _wait_first_heartbeat(self, timeout_s: float) -> None:
        if wait_until(
            self.clock, lambda: self._state.heartbeats > 0, timeout_s, self._cond, self._halt
        ):
            return
        if self._halt.is_set():
            raise LinkError("interrupted while waiting for the first heartbeat", self.config.name)
        t = self._transport
        where = t.describe() if t is not None else self.config.connection
        c = self.rx_counters()
        heard = (
            f"{c.datagrams} datagrams/reads arrived but none held a HEARTBEAT from "
            + (f"system {self.config.sysid} " if self.config.sysid else "an autopilot ")
            + "component 1"
            if c.datagrams
            else "nothing arrived at all"
        )
        hint = self.link_hint()
        raise VehicleTimeout(
            self.config.name,
            f"a HEARTBEAT from the autopilot on {where}",
            timeout_s,
            f"{heard}: is the vehicle running and sending to this endpoint?"
            + (f" ({hint})" if hint else ""),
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

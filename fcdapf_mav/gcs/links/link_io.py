"""One vehicle link's I/O: its transport, the receive path, what the link learns from it, sending.

:class:`LinkIO` owns the transport (:mod:`.wire`: UDP in/out, TCP, serial) and its receive path
(:mod:`.receiver`: one parser per sender, only the vehicle's address and system id kept,
signatures checked), folds every accepted message into the link's state (the backend's
:meth:`LinkIO._handle`), writes the ``.tlog`` of every frame both ways, and holds the condition
variable every wait of the link blocks on, with the waits themselves and what a timeout says.
The thread that drives it on a schedule is :class:`~fcdapf_mav.gcs.links.transport.LinkThread`.

Link loss is decided on evidence: any accepted frame from the vehicle counts as alive; the link
is lost after ``link_loss_s`` of the link's clock without one, and is back as soon as one
arrives (the runner decides what a loss means for the mission).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from typing import Any

from fcdapf_mav.gcs.clock import Clock, wait_until
from fcdapf_mav.gcs.errors import LinkError, VehicleTimeout
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import LinkConfig
from fcdapf_mav.gcs.links.endpoint import EndpointError, parse_connection
from fcdapf_mav.gcs.links.receiver import RawFrame, Receiver, RxCounters
from fcdapf_mav.gcs.links.wire import Address, Transport, make_transport
from fcdapf_mav.gcs.telemetry import VehicleState
from fcdapf_mav.logs.tlog import TlogWriter

DECODED_IDS = frozenset(codec.message_id(name) for name in codec.DECODED)
"""Message ids the receive path decodes (the rest is logged and counted undecoded)."""

logger = logging.getLogger(__name__)


class LinkIO:
    """The transport, receive path, state and waits of one vehicle link.

    Subclasses implement :meth:`_handle` (and may implement :meth:`_heard_again`).
    """

    def __init__(self, config: LinkConfig, clock: Clock, tlog: TlogWriter | None = None) -> None:
        self.config = config
        self.clock = clock
        self.tlog = tlog
        self.frame_offset_ne_m = config.frame_offset_ne_m
        self._transport: Transport | None = None
        self._receiver: Receiver | None = None
        self._mav = codec.new_mavlink(config.gcs_sysid, config.gcs_compid, config.signing)
        """The link's encoder: our source ids, the sequence number and signing."""
        self._stop = threading.Event()
        self._halt = threading.Event()
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._state = VehicleState(name=config.name, sysid=config.sysid or 0)
        self._sysid: int | None = config.sysid
        self._traffic: dict[int, tuple[float, float, float, float]] = {}
        self._seq: dict[tuple[int, int], int] = {}
        self._last_rx_s = -math.inf
        self.seen: dict[str, float] = {}
        """Message name -> vehicle time (s) it was first received."""
        self.link_losses = 0
        self.lost_at_s: float | None = None
        """Vehicle time (s) the link was last declared lost (None while it never was)."""
        self.rx_bytes_handled = 0
        """Bytes read from the transport and handled (lockstep: compared with what the
        emulator sent)."""
        self.tx_bytes_sent = 0
        """Bytes the transport took (not dropped)."""

    # ----------------------------------------------------------------- hooks
    def _handle(self, msg: Any, now: float) -> None:
        """Fold one received (and already logged) message into the link."""
        raise NotImplementedError

    def _heard_again(self, now: float, silent_s: float) -> None:
        """Hook: a read at ``now`` accepted messages, ``silent_s`` (vehicle s) after the last one
        that did."""

    # ----------------------------------------------------------------- transport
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

    def interrupt(self) -> None:
        """Make every wait of this link return at once (orderly stop); see clear_interrupt."""
        self._halt.set()
        with self._cond:
            self._cond.notify_all()

    def clear_interrupt(self) -> None:
        """Allow waits again (the failsafe sequence after an interrupt)."""
        if not self._stop.is_set():
            self._halt.clear()

    # ----------------------------------------------------------------- receive path
    def _receive(self, now: float | None = None) -> list[Any]:
        """Read what the transport has; log and handle each accepted message (at clock time
        ``now``, default the clock's now: the hub reads its clock once for all the links it
        serves in one round); return them."""
        t, rx = self._transport, self._receiver
        if t is None or rx is None:
            return []
        accepted: list[Any] = []
        n_bytes = 0
        for address, data in t.read():
            n_bytes += len(data)
            accepted.extend(rx.feed(address, data))
        try:
            return self._handle_accepted(accepted, now)
        finally:
            self.rx_bytes_handled += n_bytes

    def _handle_accepted(self, accepted: list[Any], now: float | None = None) -> list[Any]:
        """Log and handle the messages one read accepted (at clock time ``now``, default the
        clock's now); return them."""
        if not accepted:
            return accepted
        rx = self._receiver
        if now is None:
            now = self.clock.now_s()
        silent_s = now - self._last_rx_s
        self._last_rx_s = now
        self._heard_again(now, silent_s)
        if self._sysid is None:
            self._sysid = rx.sysid
        raw_packets = raw_lost = 0
        if self.tlog is not None:
            self.tlog.write_many([msg.get_msgbuf() for msg in accepted], now)
        for msg in accepted:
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

    # ----------------------------------------------------------------- sending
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

    # ----------------------------------------------------------------- state and waits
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

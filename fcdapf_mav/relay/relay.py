"""``Relay``: the fault-injection relay's loop and its runtime control API.

One thread owns the sockets: it waits in ``select`` (epoll) on every link's two sockets, splits
each datagram into frames, learns the vehicle's address, system id and time, applies the
direction's rules and either sends at once or pushes onto a heap of delayed deliveries. Timed
plan events, cuts and injection bursts are served by the same loop. Every other thread talks to
it through methods that take the relay's lock, so state has one owner you can see.

    with Relay(RelayConfig(links=(LinkConfig(listen=14540, gcs=15540),))) as relay:
        relay.set_faults(0, "to_gcs", Faults(drop=0.1))
        relay.cut(0, seconds=3)
        relay.inject(0, "mixed", 10_000, source_ports=1000)
        print(relay.counters()["14540"].to_gcs.dropped)

The constructor opens nothing; ``start`` binds (``RelayIOError`` if a port is taken).
"""

from __future__ import annotations

import logging
import math
import selectors
import socket
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from fcdapf_mav.relay.addresses import Address, format_address
from fcdapf_mav.relay.config import RelayConfig
from fcdapf_mav.relay.control import FaultControl
from fcdapf_mav.relay.counters import LinkCounters
from fcdapf_mav.relay.errors import RelayConfigError, RelayError, RelayStateError
from fcdapf_mav.relay.eventlog import EventLog
from fcdapf_mav.relay.faults import BOTH, DIRECTIONS, TO_GCS, Faults, check_direction, rules_from
from fcdapf_mav.relay.forward import Forwarder
from fcdapf_mav.relay.hostile import InjectSpec
from fcdapf_mav.relay.links import LinkState

log = logging.getLogger(__name__)

MAX_WAIT_S = 0.2
FLUSH_EVERY_S = 0.25
READ_SIZE = 65535

LinkRef = int | str
"""A link by index (0-based, config order) or by name; ``"all"`` where the method allows it.
An unknown link raises ``RelayConfigError``."""


class Relay:
    """A MAVLink-aware UDP fault-injection relay for one or more vehicle links."""

    def __init__(self, config: RelayConfig) -> None:
        self.config = config
        plan = config.plan
        self.seed = config.effective_seed
        self._lock = threading.RLock()
        self._links = []
        for i, link in enumerate(config.links):
            rules = {d: getattr(link, d) + plan.static_rules(link.name, d) for d in DIRECTIONS}
            self._links.append(LinkState(i, link, rules, self.seed))
        self._by_name = {link.name: link for link in self._links}
        self._log = EventLog(config.events_path, config.events_in_memory)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._t0 = 0.0
        self._error: BaseException | None = None
        self._started = False
        self._internal_logged = 0
        self._control = FaultControl(self._links, plan, self.seed, self._emit)
        self._forward = Forwarder(self._links, self._emit, self._control.vehicle_time_moved)

    # --- lifecycle -------------------------------------------------------------------------------
    def start(self) -> Relay:
        """Bind every link's sockets, open the event log, start the loop thread."""
        with self._lock:
            if self._started:
                raise RelayStateError("Relay.start(): already started")
            opened = []
            try:
                for link in self._links:
                    link.open(self.config.socket_buffer_bytes)
                    opened.append(link)
                self._t0 = time.monotonic()
                self._log.open(self._t0)
            except BaseException:
                for link in opened:
                    link.close()
                raise
            self._wake_r, self._wake_w = socket.socketpair()
            self._wake_r.setblocking(False)
            self._wake_w.setblocking(False)
            self._started = True
            self._stop.clear()
            self._control.schedule_plan(self._t0)
            self._control.run(self._t0)  # events at 0 s hold before the first datagram
            self._emit(
                "relay_start",
                seed=self.seed,
                links=[
                    {
                        "link": link.name,
                        "listen": format_address(link.listen_address()),
                        "gcs": format_address(link.cfg.gcs),
                        "gcs_side": format_address(link.gcs_side_address() or ("", 0)),
                        "to_gcs": [r.as_dict() for r in link.sides[TO_GCS].rules],
                        "to_vehicle": [r.as_dict() for r in link.sides["to_vehicle"].rules],
                    }
                    for link in self._links
                ],
            )
            self._thread = threading.Thread(target=self._run, name="fcdapf-relay", daemon=True)
            self._thread.start()
        for link in self._links:
            log.info(
                "relay %s: vehicle → %s → (from %s) → gcs %s",
                link.name,
                format_address(link.listen_address()),
                format_address(link.gcs_side_address() or ("", 0)),
                format_address(link.cfg.gcs),
            )
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the loop, drop what is still delayed or held, close sockets and the event log
        (idempotent). Re-raises a loop crash as ``RelayError``."""
        thread = self._thread
        if thread is not None:
            self._stop.set()
            self._wake()
            thread.join(timeout_s)
            if thread.is_alive():  # pragma: no cover - the loop waits at most MAX_WAIT_S
                log.error("relay: loop did not stop within %.1f s", timeout_s)
            self._thread = None
        with self._lock:
            if self._started:
                pending = self._forward.pending()
                self._control.close_jobs()
                self._emit(
                    "relay_stop",
                    pending_dropped=pending,
                    counters={n: c.as_dict() for n, c in self._counters_locked().items()},
                )
                self._forward.clear()
            for link in self._links:
                link.close()
            if self._wake_r is not None:
                self._wake_r.close()
                self._wake_w.close()  # type: ignore[union-attr]
                self._wake_r = self._wake_w = None
            self._log.close()
            self._started = False
        if self._error is not None:
            err, self._error = self._error, None
            raise RelayError(f"relay loop crashed: {err!r}") from err

    def __enter__(self) -> Relay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        """Whether the loop thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    # --- views -----------------------------------------------------------------------------------
    @property
    def link_names(self) -> list[str]:
        return [link.name for link in self._links]

    def listen_address(self, link: LinkRef) -> Address:
        """Where the vehicle must send (the bound address once started)."""
        with self._lock:
            return self._link(link).listen_address()

    def listen_port(self, link: LinkRef) -> int:
        return self.listen_address(link)[1]

    def gcs_side_address(self, link: LinkRef) -> Address | None:
        """The relay's own socket the ground station hears from (None before start)."""
        with self._lock:
            return self._link(link).gcs_side_address()

    def vehicle_address(self, link: LinkRef) -> Address | None:
        """The vehicle's address as last seen (None until it sent something)."""
        with self._lock:
            return self._link(link).vehicle_addr

    def vehicle_sysid(self, link: LinkRef) -> int | None:
        """The vehicle's system id, from its first CRC-valid component-1 HEARTBEAT."""
        with self._lock:
            return self._link(link).vehicle_sysid

    def vehicle_time_s(self, link: LinkRef) -> float | None:
        """The vehicle's ``time_boot_ms`` / 1000 from its latest CRC-valid telemetry."""
        with self._lock:
            return self._link(link).vehicle_time_s

    def time_s(self) -> float:
        """Wall seconds since ``start`` (the plan's ``wall`` clock)."""
        return time.monotonic() - self._t0 if self._started else 0.0

    def counters(self) -> dict[str, LinkCounters]:
        """Copies of every link's counters, by link name (config order)."""
        with self._lock:
            return self._counters_locked()

    def pending(self) -> int:
        """Units delayed or held back for reordering and not sent yet."""
        with self._lock:
            return self._forward.pending()

    def events(self, event: str | None = None) -> list[dict[str, Any]]:
        """Recent events (``config.events_in_memory`` at most), optionally of one kind."""
        with self._lock:
            recent = self._log.recent()
        return [e for e in recent if event is None or e["event"] == event]

    def wait_for(
        self, predicate: Callable[[Relay], bool], timeout_s: float, poll_s: float = 0.005
    ) -> bool:
        """Wait until ``predicate(self)`` holds (checked under the lock); False on timeout."""
        deadline = time.monotonic() + timeout_s
        waiter = threading.Event()
        while True:
            with self._lock:
                if predicate(self):
                    return True
            if time.monotonic() >= deadline:
                return False
            waiter.wait(poll_s)

    # --- runtime control -------------------------------------------------------------------------
    def set_faults(
        self, link: LinkRef, direction: str, faults: Faults | Sequence[Faults] | None
    ) -> None:
        """Replace the rules of ``direction`` (``to_gcs``, ``to_vehicle`` or ``both``) on
        ``link`` (or ``"all"``); None or ``[]`` clears them. Allowed before ``start``."""
        direction = check_direction("direction", direction, allow_both=True)
        rules = rules_from("faults", faults)
        with self._lock:
            self._control.set_faults(self._links_of(link), direction, rules, "api")

    def cut(
        self,
        link: LinkRef,
        seconds: float | None = None,
        *,
        direction: str = BOTH,
        clock: str = "wall",
    ) -> None:
        """Cut ``link`` (or ``"all"``) in ``direction`` now, for ``seconds`` on ``clock``
        (``wall``, or ``vehicle``: that link's vehicle time) or, with None, until ``restore``."""
        direction = check_direction("direction", direction, allow_both=True)
        if seconds is not None and (not math.isfinite(seconds) or seconds < 0):
            raise ValueError(f"cut(seconds={seconds!r}): expected a duration >= 0 or None")
        if clock not in ("wall", "vehicle"):
            raise ValueError(f"cut(clock={clock!r}): expected 'wall' or 'vehicle'")
        with self._lock:
            self._need_running("cut")
            links = self._links_of(link)
            if clock == "vehicle":
                for ls in links:
                    if ls.vehicle_time_s is None:
                        raise RelayStateError(
                            f"cut({ls.name!r}, clock='vehicle'): no vehicle time heard yet"
                        )
            now = time.monotonic()
            for ls in links:
                self._control.cut(ls, direction, seconds, clock, "api", now)
        self._wake()

    def restore(self, link: LinkRef = "all", *, direction: str = BOTH) -> None:
        """End any cut on ``link`` (or ``"all"``) in ``direction``."""
        direction = check_direction("direction", direction, allow_both=True)
        with self._lock:
            self._need_running("restore")
            for ls in self._links_of(link):
                self._control.restore(ls, direction, "restore")

    def inject(
        self,
        link: LinkRef,
        kind: str,
        count: int,
        *,
        target: str = "gcs",
        rate_hz: float | None = None,
        source_ports: int = 1,
        sysid: int | None = None,
        target_sysid: int | None = None,
    ) -> None:
        """Start a burst of ``count`` hostile datagrams of ``kind`` (see ``hostile.KINDS``) on
        ``link`` (or ``"all"``) toward its ground station or vehicle; returns at once, the loop
        sends them (``counters()[..].injected_to_gcs`` counts)."""
        spec = InjectSpec(kind, count, target, rate_hz, source_ports, sysid, target_sysid)
        with self._lock:
            self._need_running("inject")
            for ls in self._links_of(link):
                self._control.start_job(ls, spec, "api", time.monotonic())
        self._wake()

    def injections_running(self) -> int:
        """Bursts started (API or plan) that have not sent all their datagrams yet."""
        with self._lock:
            return self._control.jobs_running()

    # --- loop ------------------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # pragma: no cover - a bug; surfaced by stop()
            log.exception("relay loop crashed")
            self._error = exc

    def _loop(self) -> None:
        sel = selectors.DefaultSelector()
        try:
            sel.register(self._wake_r, selectors.EVENT_READ, None)  # type: ignore[arg-type]
            for link in self._links:
                sel.register(link.vsock, selectors.EVENT_READ, (link, TO_GCS))  # type: ignore[arg-type]
                sel.register(link.gsock, selectors.EVENT_READ, (link, "to_vehicle"))  # type: ignore[arg-type]
            last_flush = time.monotonic()
            while not self._stop.is_set():
                with self._lock:
                    timeout = max(
                        0.0, min(self._next_due(), MAX_WAIT_S + time.monotonic()) - time.monotonic()
                    )
                ready = sel.select(timeout)
                with self._lock:
                    for key, _ in ready:
                        if key.data is None:
                            self._drain_wake()
                        else:
                            self._read(key.fileobj, *key.data)  # type: ignore[arg-type]
                    now = time.monotonic()
                    self._run_due(now)
                    if now - last_flush >= FLUSH_EVERY_S:
                        self._log.flush()
                        last_flush = now
        finally:
            sel.close()

    def _read(self, sock: socket.socket, link: LinkState, direction: str) -> None:
        for _ in range(self.config.max_reads_per_socket):
            try:
                data, addr = sock.recvfrom(READ_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error reported on a later call: nothing to read
                continue
            try:
                self._forward.handle(link, direction, data, (addr[0], addr[1]), time.monotonic())
            except Exception:  # never let one datagram stop the relay
                link.sides[direction].counters.internal_errors += 1
                if self._internal_logged < 5:
                    self._internal_logged += 1
                    log.exception("relay %s %s: datagram not processed", link.name, direction)

    def _run_due(self, now: float) -> None:
        self._forward.run_due(now)
        self._control.run(now)

    def _next_due(self) -> float:
        return min(self._forward.next_due(), self._control.next_due())

    def _wake(self) -> None:
        w = self._wake_w
        if w is not None:
            try:
                w.send(b"x")
            except OSError:  # buffer full: the loop is awake anyway
                pass

    def _drain_wake(self) -> None:
        try:
            while self._wake_r is not None and self._wake_r.recv(4096):
                pass
        except (BlockingIOError, InterruptedError, OSError):
            pass

    # --- helpers ---------------------------------------------------------------------------------
    def _emit(self, event: str, link: LinkState | None = None, **fields: Any) -> None:
        if link is not None:
            fields = {"link": link.name, "t_vehicle_s": link.vehicle_time_s, **fields}
        self._log.emit(time.monotonic(), event, **fields)

    def _counters_locked(self) -> dict[str, LinkCounters]:
        return {link.name: link.counters.copy() for link in self._links}

    def _need_running(self, what: str) -> None:
        if not self._started:
            raise RelayStateError(f"Relay.{what}(): the relay is not started")

    def _link(self, ref: LinkRef) -> LinkState:
        if isinstance(ref, int) and not isinstance(ref, bool) and 0 <= ref < len(self._links):
            return self._links[ref]
        if isinstance(ref, str) and ref in self._by_name:
            return self._by_name[ref]
        raise RelayConfigError(
            "link", ref, f"an index 0..{len(self._links) - 1} or one of {self.link_names}"
        )

    def _links_of(self, ref: LinkRef) -> list[LinkState]:
        return list(self._links) if ref == "all" else [self._link(ref)]

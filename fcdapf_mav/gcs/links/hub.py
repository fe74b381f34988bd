"""One service thread for every link on one clock: :class:`LinkHub`.

A link (:class:`~fcdapf_mav.gcs.links.transport.LinkThread`) has a schedule in its clock's
time (GCS heartbeat, link-loss check, setpoint re-send) and a socket to read. The hub serves
the schedules and the sockets of all the links that share a clock from one thread: one
``poll`` over every link's socket, then each link whose data arrived or whose slot is due, in
the order the links joined.

Why one thread and not one per link: the ground station is one Python process, so its threads
take turns on one interpreter lock. With 100 vehicles, 100 link threads woke for every datagram
and queued for that lock behind each other and the planner; the setpoint stream's p99 interval
was twice its period. One hub reads whatever arrived on any link in one wake-up.

Which links share a hub follows their clock (:func:`join`): the built-in emulator's vehicles run
on one clock and share one hub; external vehicles each run on their own vehicle clock
(``FleetClock.vehicle_clock``), so each real autopilot keeps a thread of its own and one
vehicle's silence or slow serial port delays no other.

Under the lockstep clock (:mod:`fcdapf_mav.gcs.lockstep`) the hub has no thread: the driver
serves it (:meth:`LinkHub.serve_round`) in its own thread whenever it looks at the ground
station, before it lets any wait go on or time move. Every slot and every datagram is thus served
at the instant it belongs to, and an advance and the reading of its telemetry follow one another
without a thread hand-over.

One link's fault stays its own: an exception in its schedule or its receive path is logged and
that link rests :data:`ERROR_BACKOFF_WALL_S` (wall) before it is served again; the others go on.
"""

from __future__ import annotations

import logging
import math
import select
import socket
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import ExitStack, contextmanager
from typing import TYPE_CHECKING, Any

from fcdapf_mav.gcs.clock import Clock, wall_wait_s

if TYPE_CHECKING:
    from fcdapf_mav.gcs.links.transport import LinkThread

logger = logging.getLogger(__name__)

NO_FD_POLL_WALL_S = 0.002
"""Transport without a file descriptor yet (TCP not connected): wall seconds between polls."""
WAIT_CAP_WALL_S = 0.02
"""Longest wall wait between two looks at the schedules (the clock's rate may change)."""
DUE_SLACK_S = 1e-6
"""A schedule slot this close (clock s) counts as due (the lockstep driver's tolerance)."""
ERROR_BACKOFF_WALL_S = 0.05
"""A link whose I/O or handling raised is served again after this many wall seconds."""
_READ_EVENTS = select.POLLIN | select.POLLERR | select.POLLHUP

_registry_lock = threading.Lock()
_hubs: dict[int, LinkHub] = {}
"""id(clock) -> the hub serving that clock's links (removed when its last link leaves)."""


def join(link: LinkThread, name: str) -> LinkHub:
    """Serve ``link`` from the hub of its clock, started for it if there is none; ``name``
    names a new hub's thread (and its lockstep party)."""
    with _registry_lock:
        hub = _hubs.get(id(link.clock))
        if hub is None:
            hub = LinkHub(link.clock, name)
            _hubs[id(link.clock)] = hub
            hub.add(link)
            hub.start()
        else:
            hub.add(link)
    return hub


@contextmanager
def burst(links: Iterable[Any]) -> Iterator[None]:
    """Within the block the hubs of ``links`` serve nothing: what the caller sends to many
    links at once (the runner's setpoints of one planning tick) goes out in one run.

    Without it, each send gives the interpreter lock away while the socket call runs, the hub
    takes it for a whole round (up to a switch interval, 5 ms), and the last vehicles of a tick
    got their setpoint later by a varying amount: the jitter of the setpoint interval at 100
    vehicles. The hubs are taken in one fixed order (no two callers can deadlock)."""
    hubs = {id(h): h for link in links if (h := getattr(link, "hub", None)) is not None}
    if len(hubs) == 1:  # the built-in emulator's vehicles: one hub, no ExitStack per tick
        with next(iter(hubs.values())).burst_lock:
            yield
        return
    with ExitStack() as stack:
        for key in sorted(hubs):
            stack.enter_context(hubs[key].burst_lock)
        yield


class LinkHub:
    """The thread that serves the links of one clock (module docstring)."""

    def __init__(self, clock: Clock, name: str) -> None:
        self.clock = clock
        self._links: list[LinkThread] = []
        self._resting: dict[int, float] = {}
        """id(link) -> wall time (monotonic) its rest after an error ends."""
        self._lock = threading.RLock()
        """Held while the hub serves one link: :meth:`remove` returns only between two."""
        self.burst_lock = threading.Lock()
        """Held by the hub while it serves its links, and by :func:`burst` while a thread
        sends to many of them."""
        self._stop = threading.Event()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._thread = threading.Thread(target=self._serve, name=name, daemon=True)
        self._poller: Any = None
        self._polled_fds: tuple[int, ...] = ()
        drive = getattr(clock, "drive_hub", None)
        self.driven = drive is not None
        """Lockstep: the clock's driver serves this hub (:meth:`serve_round`); no thread."""
        if drive is not None:
            drive(self)

    # ----------------------------------------------------------------- membership
    def start(self) -> None:
        if not self.driven:
            self._thread.start()

    def add(self, link: LinkThread) -> None:
        """Serve ``link`` from the next round on (at once: the hub is woken)."""
        with self._lock:
            self._links.append(link)
        self.wake()

    def remove(self, link: LinkThread) -> None:
        """Stop serving ``link``; returns once the hub is not inside it. The last link out
        stops the hub (a later link on the same clock starts a new one)."""
        with _registry_lock:
            with self._lock:
                if link in self._links:
                    self._links.remove(link)
                self._resting.pop(id(link), None)
                last = not self._links
            if last and _hubs.get(id(self.clock)) is self:
                del _hubs[id(self.clock)]
        if last:
            self._stop.set()
            self.wake()
            if self._thread.is_alive() and self._thread is not threading.current_thread():
                self._thread.join(timeout=2.0)
            for sock in (self._wake_r, self._wake_w):
                sock.close()

    def wake(self) -> None:
        """End the hub's wait (a slot is due, a link joined, or it stops)."""
        try:
            self._wake_w.send(b"\x00")
        except OSError:  # a wake-up already pending, or closed while stopping
            pass

    @property
    def links(self) -> list[LinkThread]:
        """The links served, in the order they joined (a copy)."""
        with self._lock:
            return list(self._links)

    # ----------------------------------------------------------------- the thread
    def serve_round(self, wait_s: float = 0.0) -> bool:
        """Lockstep (:attr:`driven`): one round in the caller's thread (the driver's): every
        link's due slots, then what arrived, waiting up to ``wait_s`` (wall) for something to
        read; whether any link was readable."""
        if self._stop.is_set():
            return False
        with self._lock:
            links = list(self._links)
        with self.burst_lock:
            now = self.clock.now_s()
            fds, no_fd, _, _ = self._service_due(links, now)
            poller = self._poller_for(tuple(fds))
            ready = self._links_ready(poller.poll(max(0.0, wait_s) * 1000.0))
            for fd in ready:
                self._guarded(fds[fd], fds[fd]._receive, now)
            for link in no_fd:
                self._guarded(link, link._receive, now)
        return bool(ready)

    def _service_due(
        self, links: list[LinkThread], now: float
    ) -> tuple[dict[int, LinkThread], list[LinkThread], float, bool]:
        """Under the burst lock: the due slots of ``links`` at ``now``; the links to read (by
        descriptor, and those without one yet), the next slot, and whether a link rests."""
        reached = now + DUE_SLACK_S
        due = math.inf
        fds: dict[int, LinkThread] = {}
        no_fd: list[LinkThread] = []
        resting = False
        wall = time.monotonic()
        for link in links:
            if self._resting.get(id(link), 0.0) > wall:
                resting = True
                continue
            link_due = link.due_s
            if link_due <= reached:  # else nothing of its schedule is due: no call
                link_due = self._guarded(link, link._service, now, default=math.inf)
            due = min(due, link_due)
            fd = link.link_fileno()
            if fd is None:
                no_fd.append(link)
            else:
                fds[fd] = link
        return fds, no_fd, due, resting

    def _serve(self) -> None:
        clock = self.clock
        while not self._stop.is_set():
            with self._lock:
                links = list(self._links)
            with self.burst_lock:
                fds, no_fd, due, resting = self._service_due(links, clock.now_s())
            ready = self._wait(fds, due, bool(no_fd) or resting)
            if not ready and not no_fd:
                continue
            with self.burst_lock:
                # what else arrived while this thread waited for the lock (a burst of sends to
                # many links): read in this round too
                ready = self._ready_now(ready)
                now = clock.now_s()  # one reading for every link read in this round
                for fd in ready:
                    link = fds.get(fd)
                    if link is not None:
                        self._guarded(link, link._receive, now)
                for link in no_fd:
                    self._guarded(link, link._receive, now)

    def _wait(self, fds: dict[int, LinkThread], due: float, short: bool) -> list[int]:
        """Block until a link's socket is readable, the hub is woken or ``due`` (the earliest
        slot, clock time) comes; the readable link descriptors."""
        poller = self._poller_for(tuple(fds))
        wait = wall_wait_s(self.clock, due - self.clock.now_s(), cap_s=WAIT_CAP_WALL_S)
        if short:
            wait = min(wait, NO_FD_POLL_WALL_S)
        return self._links_ready(poller.poll(wait * 1000.0))

    def _ready_now(self, ready: list[int]) -> list[int]:
        """``ready`` and the link descriptors readable now (no wait), each once, in order."""
        more = self._links_ready(self._poller.poll(0))
        if not more:
            return ready
        return list(dict.fromkeys([*ready, *more]))

    def _links_ready(self, events: list[tuple[int, int]]) -> list[int]:
        """The link descriptors of ``poll`` events; a wake-up among them is drained (else the
        next ``poll`` would return at once)."""
        ready = []
        for fd, _ in events:
            if fd == self._wake_r.fileno():
                self._drain_wake()
            else:
                ready.append(fd)
        return ready

    def _poller_for(self, fds: tuple[int, ...]) -> Any:
        """A ``poll`` object over ``fds`` and the wake-up socket (rebuilt when they change)."""
        if self._poller is None or fds != self._polled_fds:
            poller = select.poll()
            poller.register(self._wake_r.fileno(), _READ_EVENTS)
            for fd in fds:
                poller.register(fd, _READ_EVENTS)
            self._poller, self._polled_fds = poller, fds
        return self._poller

    def _drain_wake(self) -> None:
        try:
            while self._wake_r.recv(4096):
                pass
        except OSError:  # nothing left (non-blocking) or closed
            pass

    def _guarded(self, link: LinkThread, fn: Any, *args: Any, default: Any = None) -> Any:
        """``fn(*args)`` for ``link`` under the hub's lock, if ``link`` is still served; an
        exception is logged and rests that link (the other links go on)."""
        with self._lock:
            if link not in self._links:
                return default
            try:
                return fn(*args)
            except (OSError, ValueError) as exc:  # ValueError: a socket closed under us
                if not link.stopping:
                    logger.warning("%s: link I/O error: %s", link.config.name, exc)
            except Exception:  # keep the link alive whatever one message does
                logger.exception("%s: link thread error", link.config.name)
            self._resting[id(link)] = time.monotonic() + ERROR_BACKOFF_WALL_S
            return default


__all__ = ["LinkHub", "burst", "join"]

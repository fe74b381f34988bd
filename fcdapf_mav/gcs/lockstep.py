"""Lockstep as fast as the work: the ground station's threads and the emulator's manual clock
hand time over by events, never by polling or wall-clock waits.

:class:`Lockstep` is the run's clock (the :class:`~fcdapf_mav.gcs.clock.Clock` protocol) and
the driver of the emulator's manual clock. Time moves only when nothing in the ground station can
act any more at the current instant:

* every *party* (the runner's thread, each vehicle's worker) waits in
  :func:`~fcdapf_mav.gcs.clock.wait_until` (its predicate false, its deadline ahead);
* every byte is where it was sent: each link has handled all the emulator sent it, and the
  emulator has read (and answered, in the same scheduler pass) all each link sent.

**Who drives.** The last party to wait drives, in its own thread, until it wakes a party (that
one drives next, when it waits again): while planning, the runner is the only party, and its
thread plans, advances the emulator and reads the telemetry with no thread hand-over at all.
The driver's own thread (:meth:`Lockstep.start`) drives only when no party can: before the
first wait, after a party left or detached. One thread at a time holds the role.

The driver does the I/O of both sides itself, so that nothing waits for a thread to wake for a
datagram:

* the ground station's links: it serves their hubs (:meth:`LinkHub.serve_round
  <fcdapf_mav.gcs.links.hub.LinkHub.serve_round>`: each link's due heartbeat, link check and
  setpoint re-send, then what arrived) every time it looks;
* the emulator (``Emulator.hand_io_to_caller``): its advances, and a pass of no ticks that
  reads and answers what the links sent while time stood (one pass for the setpoints of a whole
  planning tick).

Then, once all that settled, it lets the waits go on whose predicate holds or whose deadline
passed (a link's own re-send never races the runner's new setpoint), and when nobody is left to
wake it advances the emulator to the next deadline (at most one emulator scheduler pass of
ticks, which ends in one flush). Every reaction therefore happens at a vehicle instant fixed by
the flight alone: the same flight bit for bit on every run, as fast as the threads can hand
over.

Parties are explicit: a thread that acts on the vehicles must be one, or the driver might
advance while it is busy. Threads that are not (a background failsafe) still work: their waits
take the ordinary path of :func:`~fcdapf_mav.gcs.clock.wait_until` on this clock, which the
driver then advances without waiting for them (not deterministic, never stuck).

Every block has a wall-clock backstop (:data:`STALL_WALL_S`), so a lost datagram or a dead
thread ends in a warning and the flight goes on, never in a hang.

**Paced** (``pace_speedup=K``, what ``fcdapf-gcs --speedup K`` flies on the built-in emulator):
the driver also never lets vehicle time run ahead of ``K`` x the wall time since :meth:`start`;
it waits for the wall clock before an advance, never for a state. Vehicle time thus follows the
ground station when the ground station is slower than ``K`` (back-pressure: the speed-up is
absorbed, not lost as an offboard failsafe) and the wall clock otherwise. The flight is the
unpaced one, bit for bit, at any ``K``. When the ground station fell behind by more than
:data:`PACE_REANCHOR_WALL_S` the pace starts afresh from there instead of bursting to catch up.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from fcdapf_mav.gcs.links.hub import burst

if TYPE_CHECKING:
    from fcdapf_mav.gcs.clock import Clock
    from fcdapf_mav.gcs.links.hub import LinkHub

logger = logging.getLogger(__name__)

EPS_S = 1e-6
"""Deadlines within this of the clock count as reached (well below one tick)."""
IO_WAIT_WALL_S = 1.0
"""Wall seconds the driver waits for bytes counted as sent, either way, to reach the socket
they were sent to (on loopback they are there when the send returns: a backstop)."""
STALL_WALL_S = 10.0
"""Wall seconds the driver waits for the ground station to settle before it warns and advances
anyway (a datagram lost, a thread dead): the backstop, never the hand-off."""
PACE_REANCHOR_WALL_S = 0.5
"""Paced: behind the pace by more than this (wall s), the pace restarts from now."""


class CountedLink(Protocol):
    """What the driver reads of a ground-station link to know its I/O settled
    (``links.link_io.LinkIO``): the bytes it handled and the bytes it sent."""

    rx_bytes_handled: int
    tx_bytes_sent: int


@runtime_checkable
class CommandLink(Protocol):
    """A link that sends a COMMAND_LONG and waits for its ack (``PymavlinkLink.command``)."""

    def command(self, command: int, params: tuple[float, ...], what: str = "") -> int: ...


class World(Protocol):
    """What the driver needs of the emulator (``emulator_adapter.EmulatorHandle``)."""

    tick_s: float
    max_batch_ticks: int

    def vehicle_time_s(self) -> float: ...

    def advance(self, seconds: float) -> float: ...

    def io_settled(self, links: list[CountedLink]) -> bool: ...

    def serve_sent(self, links: list[CountedLink], wait_s: float) -> bool: ...

    def drive_io(self, on: bool) -> None: ...


class WallPace:
    """Vehicle time at most ``speedup`` x the wall time since :meth:`restart`: :meth:`wait`
    blocks (wall clock) until an instant is due; more than :data:`PACE_REANCHOR_WALL_S`
    behind, the pace restarts from there instead of bursting to catch up."""

    def __init__(self, speedup: float, stop: threading.Event) -> None:
        if not (math.isfinite(speedup) and speedup > 0):
            raise ValueError(f"a pace must be a finite speed-up > 0, got {speedup}")
        self.speedup = speedup
        self.waits = 0
        """Calls that waited for the wall clock (the ground station was ahead of the pace)."""
        self._stop = stop
        self._wall0 = time.monotonic()
        self._t0 = 0.0

    def restart(self, vehicle_now_s: float) -> None:
        self._wall0, self._t0 = time.monotonic(), vehicle_now_s

    def wait(self, vehicle_next_s: float, vehicle_now_s: float) -> None:
        """Return when ``vehicle_next_s`` is due (or at once when stopping)."""
        late = time.monotonic() - (self._wall0 + (vehicle_next_s - self._t0) / self.speedup)
        if late > PACE_REANCHOR_WALL_S:
            self.restart(vehicle_now_s)
        elif late < 0:
            self.waits += 1
            self._stop.wait(-late)


class Party:
    """A thread the driver waits for: busy, or waiting (what would wake it)."""

    __slots__ = (
        "busy",
        "deadline_s",
        "detached",
        "done",
        "event",
        "failed",
        "name",
        "predicate",
        "stop",
    )

    def __init__(self, name: str) -> None:
        self.name = name
        self.busy = True
        self.done = False
        self.failed = False
        self.detached = False
        self.predicate: Callable[[], bool] | None = None
        self.deadline_s = math.inf
        self.stop: threading.Event | None = None
        self.event = threading.Event()


class Lockstep:
    """The run's clock and the driver of the emulator's manual clock (see the module doc)."""

    def __init__(
        self, world: World, speedup: float = 1.0, pace_speedup: float | None = None
    ) -> None:
        self.speedup = float(speedup)
        """Only sizes the wall backstops of waits that are not a party's."""
        self._stopped = threading.Event()  # set by stop(): a pace wait ends at once
        self.pace = None if pace_speedup is None else WallPace(pace_speedup, self._stopped)
        """Paced: vehicle time at most this many times the wall clock (None: as fast as the
        work)."""
        self.world = world
        self._cv = threading.Condition(threading.RLock())
        self._parties: list[Party] = []
        self._local = threading.local()
        self._links: list[CountedLink] = []
        self._hubs: list[LinkHub] = []
        self._t0 = world.vehicle_time_s()
        self._now = self._t0
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._driving = False
        """A thread holds the driver's role (settles and advances): the last party to wait,
        or the driver's own thread when no party can."""
        self.advances = 0
        self.advances_by: dict[str, int] = {}
        """Advances per thread that drove them: its party's name, ``lockstep`` for the
        driver's own thread."""
        self.stalls = 0

    # ------------------------------------------------------------------ Clock protocol
    def now_s(self) -> float:
        """Vehicle time since the run start (s): moves only when the driver advances it."""
        return self._now - self._t0

    def observe(self, time_boot_ms: int) -> None:
        """The emulator's time is exact; telemetry adds nothing."""

    # ------------------------------------------------------------------ parties
    def enter(self, name: str) -> Party:
        """A new party, busy from now on: create it in the thread that starts the party's
        thread, so the driver cannot advance between the start and the party's first wait."""
        p = Party(name)
        with self._cv:
            self._parties.append(p)
        return p

    def bind(self, party: Party) -> None:
        """The calling thread acts as ``party`` (its waits are the party's)."""
        self._local.party = party

    def leave(self, party: Party, failed: bool = False) -> None:
        """``party`` is over (its thread ends or stops acting)."""
        with self._cv:
            party.done, party.failed, party.busy = True, failed, False
            if party in self._parties:
                self._parties.remove(party)
            if getattr(self._local, "party", None) is party:
                self._local.party = None
            self._cv.notify_all()

    def drive_hub(self, hub: LinkHub) -> None:
        """Serve ``hub`` (the links on this clock) from the driver's thread from now on."""
        with self._cv:
            self._hubs = [h for h in self._hubs if h.links] + [hub]
            self._cv.notify_all()

    def current(self) -> Party | None:
        """The calling thread's party (None: not a party)."""
        return getattr(self._local, "party", None)

    @contextmanager
    def detached(self) -> Iterator[None]:
        """The calling party stops counting while it blocks on threads that are no parties
        (failsafe, dropouts): time then runs on without it."""
        p = self.current()
        if p is None:
            yield
            return
        with self._cv:
            p.detached = True
            self._cv.notify_all()
        try:
            yield
        finally:
            with self._cv:
                p.detached = False
                p.busy = True

    def _idle_notify(self) -> None:
        """Under the lock, a party just went idle without taking the driver's role: wake the
        role's holder (or the driver's own thread) if it can act now, i.e. if no other party is
        still busy (while one is, it would only look and wait again)."""
        if not self._anyone_busy():
            self._cv.notify_all()

    def _anyone_busy(self) -> bool:
        return any(q.busy and not q.detached for q in self._parties)

    def _take_role(self) -> bool:
        """Under the lock: take the driver's role if nobody holds it and nobody is busy (the
        caller then drives, :meth:`_drive`)."""
        if self._driving or self._thread is None or self._stopping or self._anyone_busy():
            return False
        self._driving = True
        return True

    def poke(self) -> None:
        """Something outside the parties changed (an interrupt): look again."""
        with self._cv:
            self._cv.notify_all()

    # ------------------------------------------------------------------ waits
    def party_wait(
        self,
        predicate: Callable[[], bool],
        timeout_s: float,
        stop: threading.Event | None = None,
        wall_backstop_s: float | None = None,
    ) -> bool | None:
        """:func:`~fcdapf_mav.gcs.clock.wait_until` for a party; None if the caller is none.

        The driver evaluates the predicate when everything settled and wakes the party; the
        party's own check decides (same instant, same state: deterministic).
        """
        p = self.current()
        if p is None or p.detached:
            return None
        deadline = self.now_s() + timeout_s
        wall_end = time.monotonic() + (
            STALL_WALL_S + 2.0 * timeout_s if wall_backstop_s is None else wall_backstop_s
        )
        while True:
            if predicate():
                return True
            if (
                self.now_s() >= deadline - EPS_S
                or (stop is not None and stop.is_set())
                or time.monotonic() >= wall_end
            ):
                return predicate()
            with self._cv:
                p.predicate, p.deadline_s, p.stop = predicate, deadline, stop
                p.event.clear()
                p.busy = False
                drive = self._take_role()
                if not drive:
                    self._idle_notify()
            if drive:  # the last party to wait drives, in its own thread (no hand-over)
                self._drive()
            p.event.wait(None if math.isinf(wall_end) else max(0.0, wall_end - time.monotonic()))
            with self._cv:
                p.busy = True
                p.predicate, p.stop, p.deadline_s = None, None, math.inf

    def wait_for(self, predicate: Callable[[], bool]) -> None:
        """A party blocks until ``predicate()`` (other parties finishing), for as long as it
        takes in vehicle time; outside a party, returns at once (the caller blocks as before)."""
        if self.current() is None:
            return
        while not predicate():
            self.party_wait(predicate, math.inf, wall_backstop_s=math.inf)

    # ------------------------------------------------------------------ the driver
    def start(self, links: Sequence[CountedLink]) -> None:
        """Advance time from now on, settling ``links`` (the runner's, one per vehicle)."""
        self._links = list(links)
        if self.pace is not None:
            self.pace.restart(self.now_s())
        self.world.drive_io(True)
        self._thread = threading.Thread(target=self._loop, name="lockstep", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop advancing (idempotent)."""
        with self._cv:
            self._stopping = True
            self._cv.notify_all()
        self._stopped.set()
        t, self._thread = self._thread, None
        if t is not None and t is not threading.current_thread():
            t.join(5.0)
        self.world.drive_io(False)

    def _loop(self) -> None:
        """The driver's own thread: drives whenever nobody else can (before the first wait,
        after a party left or detached); the parties drive in their own threads otherwise."""
        while True:
            with self._cv:
                while not self._stopping and not self._take_role():
                    self._cv.wait()
                if self._stopping:
                    return
            self._drive()

    def _drive(self) -> None:
        """Holding the driver's role: settle and advance until a party is woken (it takes the
        role on when it waits again) or the driver stops; then give the role up."""
        tick = self.world.tick_s
        who = self.current()
        name = who.name if who is not None else "lockstep"
        try:
            while True:
                with self._cv:
                    if not self._settle():
                        return
                    n = self._batch_ticks(tick)
                if self.pace is not None:
                    # nobody acts between a settle and its advance (every party waits for
                    # time to move): the wait changes when the flight happens, not what
                    self.pace.wait(self.now_s() + n * tick, self.now_s())
                with self._cv:
                    self._now = self.world.vehicle_time_s() + n * tick  # before any reply
                with burst(self._links):  # the hub reads the pass's flush in one round
                    self.world.advance(n * tick)
                self.advances += 1
                self.advances_by[name] = self.advances_by.get(name, 0) + 1
        except Exception:  # the emulator stopped under us (shutdown) or crashed
            if not self._stopping:
                logger.exception("lockstep driver")
            with self._cv:
                self._stopping = True  # time cannot move any more: every wait ends on its own
        finally:
            with self._cv:
                self._driving = False
                self._cv.notify_all()

    def _settle(self) -> bool:
        """Under the lock: move the bytes and wake whoever can act. True when nobody can (time
        may move), False when a party was woken or the driver stops."""
        wall_end = time.monotonic() + STALL_WALL_S
        while not self._stopping:
            state = self._step()
            if state == "quiet":
                return True
            if state == "woke":
                return False
            if state == "moved":
                continue
            left = wall_end - time.monotonic()
            if left <= 0:
                self.stalls += 1
                logger.warning(
                    "lockstep: the ground station did not settle within %g s at %.2f s (%s); "
                    "advancing anyway",
                    STALL_WALL_S,
                    self.now_s(),
                    state,
                )
                return True
            self._cv.wait(left)
        return False

    def _step(self) -> str:
        active = [p for p in self._parties if not p.detached]
        for p in active:
            if p.busy:
                return "busy: " + ", ".join(q.name for q in active if q.busy)
        for hub in self._hubs:  # the links' due slots, and what arrived (this thread serves)
            hub.serve_round()
        if not self.world.io_settled(self._links):
            # what the links sent, the emulator reads and answers here (this thread serves it)
            if self.world.serve_sent(self._links, IO_WAIT_WALL_S):
                return "moved"
            # what the emulator sent, still on its way to a link's socket
            if any(hub.serve_round(IO_WAIT_WALL_S) for hub in self._hubs):
                return "moved"
            return "bytes in flight"
        now = self.now_s() + EPS_S
        woke = False
        for p in active:  # the waits
            if self._runnable(p, now):
                p.busy = True
                p.event.set()
                woke = True
        return "woke" if woke else "quiet"

    @staticmethod
    def _runnable(p: Party, now: float) -> bool:
        if p.deadline_s <= now or (p.stop is not None and p.stop.is_set()):
            return True
        try:
            return p.predicate is not None and bool(p.predicate())
        except Exception:  # let the party raise it itself
            return True

    def _batch_ticks(self, tick: float) -> int:
        """Ticks up to the earliest deadline of a wait: at least one, at most one emulator
        scheduler pass (which ends in one flush, so no party sees half a batch).

        The links' own slots (heartbeat, link check, setpoint re-send) do not shorten a batch:
        they run at its end, a fixed instant too, at most one pass late (80 ms: the stream's
        re-send is a keep-alive, and while planning the runner pushes every period).
        """
        deadline = min(
            (p.deadline_s for p in self._parties if not p.detached),
            default=math.inf,
        )
        left = deadline - self.now_s()
        if not math.isfinite(left):
            return self.world.max_batch_ticks
        n = math.ceil(left / tick - 1e-6)
        return max(1, min(self.world.max_batch_ticks, n))


def align_positions(
    links: Sequence[CommandLink], hz: float, clock: Clock, stop: threading.Event
) -> None:
    """Ask each link's vehicle for LOCAL_POSITION_NED at ``hz`` (the planning rate) from now,
    then wait one period: the vehicle restarts the stream at the request, so from the end of
    the wait on its samples fall on the planning instants (each the position of its instant)
    and the ground station decodes one position per planning period instead of one per
    emulator tick. Lockstep only (the instant of the request is exact)."""
    from fcdapf_mav.gcs.clock import wait_until
    from fcdapf_mav.gcs.links import codec

    msgid = float(codec.message_id("LOCAL_POSITION_NED"))
    for link in links:
        link.command(
            codec.MAV_CMD_SET_MESSAGE_INTERVAL,
            (msgid, 1e6 / hz),
            f"LOCAL_POSITION_NED at {hz:g} Hz",
        )
    wait_until(clock, stop.is_set, 1.0 / hz)

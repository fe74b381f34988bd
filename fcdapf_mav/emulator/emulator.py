"""The emulator: N vehicles, their links, and the one scheduler that owns time.

``Emulator(config)`` opens nothing; ``start()`` binds the sockets, builds the vehicles and starts
one scheduler thread; ``stop()`` (or leaving the ``with`` block) joins it and closes every socket.

The scheduler pass, repeated until stopped:

1. wait for input or for the next tick (``select`` with a timeout, never longer than a tick);
2. read the links that are readable (bounded per socket) and hand frames to their vehicle, which
   answers at once (acks never wait for a tick);
3. run the ticks that are due: at most ``MAX_TICKS_PER_PASS`` before going back to step 2, so a
   catch-up or a flood can starve neither the physics nor the I/O;
4. flush every link's queued frames (packed into few datagrams).

Vehicle time advances only in ticks of ``tick_s`` (``steps_per_tick`` physics steps of ``dt_s``).
With the wall clock the target vehicle time is ``speedup`` x elapsed wall time; if the emulator
falls more than ``max_lag_s`` behind it stops trying to catch up (``lag_resets``: from there
it is one pass behind) instead of bursting. With the manual clock time moves only inside
``advance(seconds)``, which runs the passes in the caller's thread (lockstep: no hand-over to
the scheduler thread and back per advance); the scheduler thread then only reads and answers.

All state is touched under ``self.lock`` (held by the scheduler for each pass, released while it
waits), so other threads may read vehicles through ``vehicle_status`` or ``with emu.lock``; what
those reports hold is :mod:`.status`.
"""

from __future__ import annotations

import logging
import math
import select
import socket
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from fcdapf_mav.control.errors import NonFiniteStateError
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.emulator.ardupilot import ArduPilotFlavour
from fcdapf_mav.emulator.config import EmulatorConfig
from fcdapf_mav.emulator.errors import EmulatorError, EmulatorStateError
from fcdapf_mav.emulator.flavour import Flavour
from fcdapf_mav.emulator.link import Link, client_string, make_link
from fcdapf_mav.emulator.px4 import Px4Flavour
from fcdapf_mav.emulator.status import (
    EmulatorStats,
    VehicleStatus,
    link_stats,
    vehicle_stats,
    vehicle_status,
)
from fcdapf_mav.emulator.vehicle import EmulatedVehicle
from fcdapf_mav.emulator.wire_kernel import KinematicWire

log = logging.getLogger(__name__)

MAX_TICKS_PER_PASS = 8
"""Ticks run back to back before the scheduler polls the sockets again."""
MAX_WAIT_S = 0.05
"""Longest select() wait (wall s), so stop() and advance() are noticed promptly."""

FLAVOURS: dict[str, type[Flavour]] = {"px4": Px4Flavour, "ardupilot": ArduPilotFlavour}

T = TypeVar("T")


class Emulator:
    """N emulated MAVLink vehicles behind PX4- or ArduPilot-like links. See the module doc."""

    def __init__(self, config: EmulatorConfig | None = None, **overrides: Any) -> None:
        cfg = config if config is not None else EmulatorConfig()
        self.config = cfg.with_changes(**overrides) if overrides else cfg
        self.lock = threading.RLock()
        self.vehicles: list[EmulatedVehicle] = []
        self.fleet: Fleet | None = None
        """Every vehicle's physics and controller, stepped in one call per tick (from start)."""
        self.wire: KinematicWire | None = None
        """Every vehicle's kinematic telemetry, sent in one call per tick (from start)."""
        self._links: list[tuple[Link, EmulatedVehicle]] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._time_cv = threading.Condition(self.lock)
        self._ticks = 0
        self._manual_target_ticks = 0
        self._passes = 0
        self._lag_resets = 0
        self._wall_start = 0.0
        self._error: BaseException | None = None
        self._started = False
        self._owners: dict[int, EmulatedVehicle] = {}
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._traffic_epoch_s = self.config.traffic_epoch_s
        self._traffic_next_s = 0.0
        self._io_cv = threading.Condition(self.lock)
        """Notified when the links are handed back to the scheduler thread, or at stop."""
        self._caller_io = False
        """Manual clock: the scheduler thread leaves the links to :meth:`advance` and
        :meth:`serve` (see :meth:`hand_io_to_caller`)."""

    # --- lifecycle -------------------------------------------------------------------------------
    def start(self) -> Emulator:
        """Open the links, build the vehicles, start the scheduler thread. Returns ``self``."""
        if self._started:
            raise EmulatorStateError("Emulator.start(): already started")
        cfg = self.config
        flavour = FLAVOURS[cfg.autopilot]()
        # One fleet for every vehicle: one compiled call per tick (each vehicle its slot).
        self.fleet = Fleet(
            cfg.n_vehicles, airframe=cfg.airframe, params=cfg.control_params, dt_s=cfg.dt_s
        )
        # Compile (or load) the controller kernel now, not on the scheduler's first tick.
        Fleet(1, airframe=cfg.airframe, params=cfg.control_params, dt_s=cfg.dt_s).step(1)
        start_unix = time.time()
        opened: list[Link] = []
        specs = [cfg.links(i) for i in range(cfg.n_vehicles)]
        self.wire = KinematicWire(self.fleet.state, self.fleet.omega, sum(len(s) for s in specs))
        try:
            for i in range(cfg.n_vehicles):
                links = [make_link(spec) for spec in specs[i]]
                for link in links:
                    link.open()
                    opened.append(link)
                v = EmulatedVehicle(i, cfg, flavour, links, start_unix, self.fleet, self.wire)
                self.vehicles.append(v)
                self._links.extend((link, v) for link in links)
            # and the telemetry kernel, on copies (nothing is sent)
            self.wire.compile()
        except BaseException:
            for link in opened:
                link.close()
            self.vehicles.clear()
            self._links.clear()
            raise
        self._owners = {id(link): v for link, v in self._links}
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._started = True
        self._stop.clear()
        self._wall_start = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name="fcdapf-sitl-scheduler", daemon=True)
        self._thread.start()
        log.info(
            "emulator started: %d %s vehicle(s), speedup %g, clock %s: %s",
            cfg.n_vehicles,
            cfg.autopilot,
            cfg.speedup,
            cfg.clock,
            ", ".join(self.connection_strings()),
        )
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the scheduler and close every socket (idempotent). Re-raises a scheduler crash
        as ``EmulatorError``."""
        thread = self._thread
        if thread is not None:
            self._stop.set()
            self._wake()
            with self._time_cv:
                self._time_cv.notify_all()
                self._io_cv.notify_all()
            thread.join(timeout_s)
            if thread.is_alive():  # pragma: no cover - the loop waits at most MAX_WAIT_S
                log.error("emulator: scheduler did not stop within %.1f s", timeout_s)
            self._thread = None
        for link, _ in self._links:
            link.close()
        if self._wake_r is not None:
            self._wake_r.close()
            self._wake_w.close()
            self._wake_r = self._wake_w = None
        if self._started:
            log.info("emulator stopped at vehicle time %.3f s", self.time_s)
        self._started = False
        if self._error is not None:
            err, self._error = self._error, None
            raise EmulatorError(f"emulator scheduler crashed: {err!r}") from err

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        """Whether the scheduler thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    # --- time ------------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Current vehicle time (s)."""
        return self._ticks * self.config.tick_s

    def advance(self, seconds: float) -> float:
        """Manual clock: run ``seconds`` of vehicle time (rounded to ticks) in the calling thread
        and return the new vehicle time. ``EmulatorStateError`` with the wall clock, before
        start, or once the emulator stopped."""
        if self.config.clock != "manual":
            raise EmulatorStateError("Emulator.advance(): only with clock='manual'")
        if not self.running:
            raise EmulatorStateError("Emulator.advance(): the emulator is not running")
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"advance(seconds={seconds!r}): expected a finite number >= 0")
        n = round(seconds / self.config.tick_s)
        with self._time_cv:
            self._manual_target_ticks = max(self._manual_target_ticks, self._ticks) + n
            target = self._manual_target_ticks
        # The passes run here, in the caller's thread: no hand-over to the scheduler thread and
        # back for every advance (with the manual clock that thread only reads and answers).
        while True:
            with self._time_cv:
                if self._ticks >= target:
                    break
                if not self.running:
                    raise EmulatorStateError(
                        f"advance({seconds}): reached {self.time_s:.3f} s of "
                        f"{target * self.config.tick_s:.3f} s: the emulator stopped"
                    )
                by_sock = self._sockets()
                try:
                    readable = select.select(list(by_sock), [], [], 0.0)[0]
                except (OSError, ValueError):  # a socket closed under us during stop()
                    readable = []
                self._pass(readable, by_sock, target)
        return self.time_s

    def serve(self, wait_s: float = 0.0) -> bool:
        """Manual clock: read and answer what arrived on every link, in the calling thread,
        without moving time (a scheduler pass of no ticks: the replies are flushed before it
        returns). Waits up to ``wait_s`` (wall) for a link to become readable; returns whether
        it read any bytes or accepted a client. ``EmulatorStateError`` as for :meth:`advance`."""
        if self.config.clock != "manual":
            raise EmulatorStateError("Emulator.serve(): only with clock='manual'")
        if not self.running:
            raise EmulatorStateError("Emulator.serve(): the emulator is not running")
        by_sock = self._sockets()
        try:
            readable = select.select(list(by_sock), [], [], max(0.0, wait_s))[0]
        except (OSError, ValueError):  # a socket closed under us during stop()
            return False
        if not readable:
            return False
        with self._time_cv:
            links = {id(by_sock[s]): by_sock[s].counters for s in readable}.values()
            before = sum(c.rx_bytes + c.clients_accepted for c in links)
            self._pass(readable, by_sock, self._ticks)
            return sum(c.rx_bytes + c.clients_accepted for c in links) != before

    def hand_io_to_caller(self, to_caller: bool = True) -> None:
        """Manual clock: from now on only :meth:`advance` and :meth:`serve` read and answer the
        links, in their caller's thread, and the scheduler thread leaves them alone (until
        called again with ``to_caller=False``).

        For a driver that owns every instant (the ground station's lockstep): what its threads
        send waits in the sockets until the driver serves it, at the same vehicle time, and no
        thread wakes for each datagram to take the interpreter lock from the sender."""
        if self.config.clock != "manual":
            raise EmulatorStateError("Emulator.hand_io_to_caller(): only with clock='manual'")
        with self._time_cv:
            self._caller_io = bool(to_caller)
            self._io_cv.notify_all()
        if self._wake_w is not None:
            self._wake()

    def wait_for(
        self, predicate: Callable[[Emulator], bool], timeout_s: float, poll_s: float = 0.01
    ) -> bool:
        """Wall clock: wait until ``predicate(self)`` (evaluated under the lock) holds; False on
        timeout. With the manual clock it advances one tick per check instead of sleeping."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self.lock:
                if predicate(self):
                    return True
            if time.monotonic() >= deadline:
                return False
            if self.config.clock == "manual":
                self.advance(self.config.tick_s)
            else:
                self._stop.wait(poll_s)

    def set_traffic_epoch(self, t_s: float | None = None) -> float:
        """Start traffic time at vehicle time ``t_s`` (default: now); returns it. Each target of
        ``config.traffic`` waits at its first waypoint until ``epoch + start_time_s``."""
        with self.lock:
            epoch = self.time_s if t_s is None else float(t_s)
            if not math.isfinite(epoch):
                raise ValueError(f"set_traffic_epoch(t_s={t_s!r}): expected a finite time (s)")
            self._traffic_epoch_s = epoch
            return epoch

    @property
    def traffic_epoch_s(self) -> float:
        """Vehicle time at which traffic time is zero (s)."""
        return self._traffic_epoch_s

    # --- views -----------------------------------------------------------------------------------
    def connection_strings(self) -> list[str]:
        """pymavlink connection string a client uses for each vehicle's first link
        (``udpin:127.0.0.1:14540`` for PX4, ``tcp:127.0.0.1:5760`` for ArduPilot)."""
        return [self.client_endpoints(i)[0][1] for i in range(self.config.n_vehicles)]

    def client_endpoints(self, i: int) -> list[tuple[str, str]]:
        """(link name, pymavlink connection string) of every link of vehicle ``i``."""
        out = []
        for spec_link in self._vehicle_links(i):
            out.append((spec_link.name, client_string(spec_link, mavsdk=False)))
        return out

    def mavsdk_urls(self) -> list[str]:
        """MAVSDK connection URL of each vehicle's first link (``udpin://127.0.0.1:14540``)."""
        return [
            client_string(self._vehicle_links(i)[0], mavsdk=True)
            for i in range(self.config.n_vehicles)
        ]

    def _vehicle_links(self, i: int) -> list[Link]:
        if self.vehicles:
            return self.vehicles[i].links
        return [make_link(spec) for spec in self.config.links(i)]

    def vehicle_status(self, i: int) -> VehicleStatus:
        """A consistent copy of vehicle ``i``'s state."""
        with self.lock:
            return vehicle_status(self.vehicles[i])

    def stats(self) -> EmulatorStats:
        """Counters of the scheduler, every link and every vehicle."""
        with self.lock:
            links = [link_stats(link, v) for link, v in self._links]
            vehicles = [vehicle_stats(v) for v in self.vehicles]
            wall = time.perf_counter() - self._wall_start if self._wall_start else 0.0
            return EmulatorStats(
                vehicle_time_s=self.time_s,
                wall_time_s=wall,
                ticks=self._ticks,
                passes=self._passes,
                lag_resets=self._lag_resets,
                links=links,
                vehicles=vehicles,
            )

    def call(self, fn: Callable[[Emulator], T]) -> T:
        """Run ``fn(self)`` under the scheduler lock (e.g. to poke a vehicle from a test)."""
        with self.lock:
            return fn(self)

    # --- the scheduler ----------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # pragma: no cover - reported by stop()
            log.exception("emulator scheduler crashed")
            self._error = exc
        finally:
            with self._time_cv:
                self._time_cv.notify_all()

    def _loop(self) -> None:
        cfg = self.config
        tick = cfg.tick_s
        manual = cfg.clock == "manual"
        speedup = cfg.speedup
        max_lag_ticks = max(1, round(cfg.max_lag_s / tick))
        anchor_wall = time.perf_counter()
        anchor_ticks = 0
        timeout = 0.0
        while not self._stop.is_set():
            if self._caller_io:  # the caller reads and answers (hand_io_to_caller)
                with self._time_cv:
                    while self._caller_io and not self._stop.is_set():
                        self._io_cv.wait()
                continue
            by_sock = self._sockets()
            try:
                readable, _, _ = select.select([self._wake_r, *by_sock], [], [], timeout)
            except (OSError, ValueError):  # a socket closed under us during stop()
                if self._stop.is_set():
                    return
                readable = list(by_sock)
            if self._wake_r in readable:
                self._drain_wakeups()
            with self._time_cv:
                if manual and self._caller_io:  # handed over while this thread waited
                    continue
                if manual:  # read and answer; the ticks run in advance()
                    self._pass(readable, by_sock, self._ticks)
                    timeout = MAX_WAIT_S
                else:
                    elapsed = time.perf_counter() - anchor_wall
                    target = anchor_ticks + int(elapsed * speedup / tick + 1e-9)
                    if target - self._ticks > max_lag_ticks:
                        # Stop catching up: from here the vehicle is one pass behind the wall
                        # clock, not max_lag_s. (Re-anchoring at no lag at all made the next
                        # pass one tick long: flat out, every third pass was.)
                        self._lag_resets += 1
                        catch_up = min(MAX_TICKS_PER_PASS, max_lag_ticks)
                        anchor_wall = time.perf_counter() - catch_up * tick / speedup
                        anchor_ticks = self._ticks
                        target = self._ticks + catch_up
                    self._pass(readable, by_sock, target)
                    if self._ticks < target:  # behind
                        timeout = 0.0
                    else:
                        due_wall = anchor_wall + ((self._ticks + 1 - anchor_ticks) * tick) / speedup
                        timeout = min(MAX_WAIT_S, max(0.0, due_wall - time.perf_counter()))

    def _sockets(self) -> dict[Any, Link]:
        """Every socket to wait on, and its link."""
        by_sock: dict[Any, Link] = {}
        for link, _ in self._links:
            for s in link.sockets():
                by_sock[s] = link
        return by_sock

    def _pass(self, readable: list[Any], by_sock: dict[Any, Link], target: int) -> None:
        """One scheduler pass, under the lock: read ``readable`` (and answer), run the ticks
        up to ``target`` (at most ``MAX_TICKS_PER_PASS``), flush every link."""
        self._passes += 1
        self._read(readable, by_sock)
        tick, steps = self.config.tick_s, self.config.steps_per_tick
        n = 0
        while self._ticks < target and n < MAX_TICKS_PER_PASS:
            self._tick(tick, steps)
            n += 1
        for link, _ in self._links:
            link.flush()
        self._time_cv.notify_all()

    def _wake(self) -> None:
        try:
            self._wake_w.send(b"\x00")
        except (BlockingIOError, OSError):  # already pending, or closed during stop()
            pass

    def _drain_wakeups(self) -> None:
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def _read(self, readable: list[Any], by_sock: dict[Any, Link]) -> None:
        max_reads = self.config.max_rx_per_poll
        owners = self._owners
        seen: set[int] = set()
        for s in readable:
            link = by_sock.get(s)
            if link is None or id(link) in seen:
                continue
            seen.add(id(link))
            v = owners[id(link)]
            for frame in link.poll(max_reads):
                v.handle(frame, link)

    def _tick(self, tick: float, steps: int) -> None:
        t = self._ticks * tick
        vehicles = self.vehicles
        for v in vehicles:
            v.pre_step(t)
        fleet = self.fleet
        assert fleet is not None, "start() builds the fleet"
        try:
            fleet.step(steps)
        except NonFiniteStateError as exc:
            for i in _failed_vehicles(fleet, exc):
                vehicles[i].physics_failed(exc)
        self._ticks += 1
        t = self._ticks * tick
        # traffic first: a client that has a tick's telemetry has that tick's traffic too
        if self.config.traffic and t + 1e-9 >= self._traffic_next_s:
            self._publish_traffic(t)
        for v in vehicles:
            v.post_step(t)
        self.wire.tick(t)

    def _publish_traffic(self, t: float) -> None:
        """ADSB_VEHICLE of every target to every vehicle in receiver range, on all its links."""
        cfg = self.config
        period = 1.0 / cfg.traffic_hz
        self._traffic_next_s = max(self._traffic_next_s + period, t)
        rng = cfg.traffic_range_m
        tt = t - self._traffic_epoch_s
        for spec in cfg.traffic:
            values = spec.adsb_values(tt, cfg.home)
            n, e, _, _ = spec.state_at(tt)
            for v in self.vehicles:
                if math.isfinite(rng):
                    vn, ve = v.shared_ne_m()
                    if math.hypot(vn - n, ve - e) > rng:
                        continue
                for link in v.links:
                    v.send(link, "ADSB_VEHICLE", values)


def _failed_vehicles(fleet: Fleet, exc: NonFiniteStateError) -> list[int]:
    """The vehicles a failed fleet step left non-finite (state or rotor speeds), and the one
    the kernel named (its first)."""
    bad = ~(np.isfinite(fleet.state).all(axis=1) & np.isfinite(fleet.omega).all(axis=1))
    if 0 <= exc.vehicle < fleet.n:
        bad[exc.vehicle] = True
    return [int(i) for i in np.flatnonzero(bad)]


__all__ = ["FLAVOURS", "Emulator"]

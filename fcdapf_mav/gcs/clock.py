"""Vehicle time for the ground station: every timeout, retry and rate follows it, none can freeze.

Under a speed-up the vehicles live K times faster than the wall clock, so the 20 Hz setpoint
stream, 1 s retries and 30 s timeouts are measured in vehicle time. Clocks:

* :class:`ScaledClock` - wall time multiplied by a nominal speed-up;
* :class:`SourceClock` - read from a function (the in-process emulator's simulated time);
* :class:`VehicleClock` - one vehicle's time from the ``time_boot_ms`` of its own telemetry (at
  the rate measured from it, extrapolated at most ``MAX_EXTRAPOLATE_S`` past the last sample),
  on the run's time axis. Each link feeds its own, and reads the fleet's time;
* :class:`FleetClock` - the run's time with external vehicles: the furthest of the vehicle
  clocks. Any vehicle still talking moves it, so one vehicle's silence stalls nothing but that
  vehicle's own samples: its link-loss check runs on the others' time.

When *no* time source moves (every vehicle silent, the emulator's thread dead, the machine
starved) a clock waits a grace (``FLEET_GRACE_WALL_S``, ``SOURCE_GRACE_WALL_S``), then runs on
at real time (``BACKSTOP_RATE``): a vehicle that really lives faster never waits for that, a
starved machine loses at most real time, and nothing can wait for ever. Every
wait (:func:`wait_until`) also has a wall-clock backstop of its own.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Protocol

RATE_WINDOW_WALL_S = 2.0
"""Wall seconds of telemetry over which a vehicle's speed-up is measured."""
RATE_MIN, RATE_MAX = 0.01, 1000.0
MAX_EXTRAPOLATE_S = 0.25
"""Vehicle seconds a vehicle clock runs on past its last sample (telemetry comes at >= 10 Hz)."""
REBOOT_JUMP_S = 5.0
"""``time_boot_ms`` going back by more than this is a reboot: the clock re-anchors."""
FLEET_GRACE_WALL_S = 1.0
"""Wall seconds every external vehicle may be silent before the fleet's time runs on by itself
(longer than a starved simulator's pause; a single silent vehicle never stalls the fleet)."""
SOURCE_GRACE_WALL_S = 2.0
"""Wall seconds the in-process emulator's time may stand still (outside lockstep holds) before
it runs on by itself (its thread is dead, or the machine is starved)."""
BACKSTOP_RATE = 1.0
"""Vehicle seconds per wall second of a stalled clock: real time, the slowest a vehicle lives
(a vehicle sped up K times runs K times faster than this)."""
BACKSTOP_FACTOR = 2.0
BACKSTOP_MIN_WALL_S = 5.0


class _Stall:
    """A clock value that follows its source, and runs on by itself only while the source is
    silent: unchanged for longer than the grace. A source that moves, however slowly (a starved
    simulator at a fraction of real time), is followed and never overtaken by the backstop."""

    def __init__(self, grace_wall_s: float) -> None:
        self.grace_wall_s = grace_wall_s
        self.value = 0.0
        self.source = 0.0
        self.source_changed_wall = time.monotonic()

    def advance(self, t: float, wall: float) -> float:
        """The clock's reading at ``wall`` given its source's reading ``t`` (monotonic)."""
        if t != self.source:
            self.source, self.source_changed_wall = t, wall
            self.value = max(self.value, t)
            return self.value
        silent = wall - self.source_changed_wall
        if silent > self.grace_wall_s:
            # run on from the last change, so the grace costs no time
            self.value += silent * BACKSTOP_RATE
            self.source_changed_wall = wall
        return self.value

    def restart(self, wall: float) -> None:
        """Standing still from now on is deliberate (lockstep)."""
        self.source_changed_wall = wall


class Clock(Protocol):
    """Vehicle time since the run start (s) and its conversion to wall waits."""

    speedup: float
    """Vehicle seconds per wall second (sizes waits and backstops)."""

    def now_s(self) -> float:
        """Vehicle time (s) since the run start; monotonic."""
        ...

    def observe(self, time_boot_ms: int) -> None:
        """A telemetry sample stamped ``time_boot_ms`` arrived now (ignored by most clocks)."""
        ...


def wall_wait_s(clock: Clock, dt_vehicle_s: float, cap_s: float = 0.05) -> float:
    """Wall seconds to wait for ``dt_vehicle_s`` of vehicle time, capped so waiters re-check."""
    return max(0.0, min(dt_vehicle_s / clock.speedup, cap_s))


def backstop_wall_s(clock: Clock, timeout_s: float) -> float:
    """The wall-clock bound of a wait of ``timeout_s`` vehicle seconds: beyond what even a
    stalled clock (running at :data:`BACKSTOP_RATE` after its grace) takes."""
    slowest = min(max(clock.speedup, RATE_MIN), BACKSTOP_RATE)
    return BACKSTOP_FACTOR * timeout_s / slowest + BACKSTOP_MIN_WALL_S


class ScaledClock:
    """Vehicle time = wall time since :meth:`reset` (or construction) x ``speedup``."""

    def __init__(self, speedup: float = 1.0) -> None:
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.speedup = float(speedup)
        self._t0 = time.monotonic()

    def reset(self) -> None:
        """Make ``now_s()`` zero now."""
        self._t0 = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._t0) * self.speedup

    def observe(self, time_boot_ms: int) -> None:
        """Not driven by telemetry."""


class SourceClock:
    """Vehicle time read from ``source()`` (s), shifted so the run starts at 0.

    :meth:`hold` marks time as held on purpose (lockstep: the runner advances the source), so
    the stall backstop stays off until :meth:`release`.
    """

    def __init__(self, source: Callable[[], float], speedup: float = 1.0) -> None:
        self.speedup = float(speedup)
        self._source = source
        self._t0 = source()
        self._lock = threading.Lock()
        self._stall = _Stall(SOURCE_GRACE_WALL_S)
        self._held = False

    def hold(self) -> None:
        """Time stands still on purpose until :meth:`release`."""
        with self._lock:
            self._held = True

    def release(self) -> None:
        """Time moves by itself again."""
        with self._lock:
            self._held = False
            self._stall.restart(time.monotonic())

    def now_s(self) -> float:
        src = self._source() - self._t0
        wall = time.monotonic()
        with self._lock:
            if self._held:
                self._stall.value = max(self._stall.value, src)
                self._stall.source = src
                self._stall.restart(wall)
                return self._stall.value
            return self._stall.advance(src, wall)

    def observe(self, time_boot_ms: int) -> None:
        """The source is exact; telemetry adds nothing."""


class VehicleClock:
    """One vehicle's time from its telemetry, on the run's time axis (see the module docstring).

    :meth:`now_s` is the fleet's time; :meth:`sample_time_s` this vehicle's own.
    """

    def __init__(
        self, fleet: FleetClock, speedup: float = 1.0, reboot_jump_s: float = REBOOT_JUMP_S
    ) -> None:
        self.speedup = float(speedup)
        self.reboot_jump_s = reboot_jump_s
        """``time_boot_ms`` going back by more than this is a reboot (inf: never, for one
        clock fed by many links, whose samples arrive out of order)."""
        self._fleet = fleet
        self._lock = threading.Lock()
        self._offset_s: float | None = None
        self._last_vt = 0.0
        self._last_wall = time.monotonic()
        self._anchor: tuple[float, float] | None = None
        self.samples = 0
        self.reboots = 0

    @property
    def heard(self) -> bool:
        """True once a sample arrived."""
        return self._offset_s is not None

    def observe(self, time_boot_ms: int, wall: float | None = None) -> None:
        """A sample of this vehicle stamped ``time_boot_ms`` arrived at ``wall`` (now)."""
        wall = time.monotonic() if wall is None else wall
        boot_s = time_boot_ms / 1000.0
        start = self._fleet.now_s() if self._offset_s is None else 0.0
        with self._lock:
            if self._offset_s is None:
                self._offset_s = start - boot_s
                self._last_vt = start
            vt = self._offset_s + boot_s
            if vt < self._last_vt - self.reboot_jump_s:  # rebooted: keep the run's axis going
                self.reboots += 1
                self._offset_s = self._last_vt - boot_s
                vt = self._last_vt
                self._anchor = None
            self.samples += 1
            if vt >= self._last_vt:
                self._last_vt, self._last_wall = vt, wall
            if self._anchor is None:
                self._anchor = (vt, wall)
            elif wall - self._anchor[1] >= RATE_WINDOW_WALL_S:
                rate = (vt - self._anchor[0]) / (wall - self._anchor[1])
                self.speedup = min(max(rate, RATE_MIN), RATE_MAX)
                self._anchor = (vt, wall)

    def sample_time_s(self, wall: float) -> float | None:
        """This vehicle's time at ``wall``: its last sample, run on at its rate for at most
        ``MAX_EXTRAPOLATE_S``; None before any sample."""
        with self._lock:
            if self._offset_s is None:
                return None
            ahead = min((wall - self._last_wall) * self.speedup, MAX_EXTRAPOLATE_S)
            return self._last_vt + max(ahead, 0.0)

    def now_s(self) -> float:
        """The run's time (the fleet's): what this link's schedule, waits and link-loss check
        run on."""
        return self._fleet.now_s()


class FleetClock:
    """The run's time with external vehicles: the furthest of the vehicle clocks; before any
    vehicle is heard, wall time x the nominal ``speedup``."""

    def __init__(self, speedup: float = 1.0) -> None:
        self.speedup = float(speedup)
        self._wall0 = time.monotonic()
        self._vehicles: list[VehicleClock] = []
        self._lock = threading.Lock()
        self._stall = _Stall(FLEET_GRACE_WALL_S)

    def vehicle_clock(self, reboot_jump_s: float = REBOOT_JUMP_S) -> VehicleClock:
        """A new vehicle clock on this run's axis (``reboot_jump_s``: see
        :class:`VehicleClock`)."""
        vc = VehicleClock(self, self.speedup, reboot_jump_s)
        with self._lock:
            self._vehicles.append(vc)
        return vc

    def now_s(self) -> float:
        wall = time.monotonic()
        samples = [t for v in list(self._vehicles) if (t := v.sample_time_s(wall)) is not None]
        if samples:
            self.speedup = max(v.speedup for v in self._vehicles if v.heard)
            t = max(samples)
        else:
            t = (wall - self._wall0) * self.speedup
        with self._lock:
            return self._stall.advance(t, wall)

    def observe(self, time_boot_ms: int) -> None:
        """Samples go to the vehicle clocks."""


def wait_until(
    clock: Clock,
    predicate: Callable[[], bool],
    timeout_s: float,
    cond: threading.Condition | None = None,
    stop: threading.Event | None = None,
    wall_backstop_s: float | None = None,
) -> bool:
    """Wait until ``predicate()`` holds or ``timeout_s`` of *vehicle* time pass.

    Wakes on ``cond`` notifications (telemetry arrival) or every few wall milliseconds; ends
    anyway after ``wall_backstop_s`` wall seconds (default :func:`backstop_wall_s`). Returns the
    final value of ``predicate()``; returns early (that value) if ``stop`` is set. On a lockstep
    clock (``gcs.lockstep``) a party's wait is woken by the driver instead, with no polling.
    """
    party_wait = getattr(clock, "party_wait", None)
    if party_wait is not None:
        got = party_wait(predicate, timeout_s, stop, wall_backstop_s)
        if got is not None:
            return bool(got)
    deadline = clock.now_s() + timeout_s
    wall_end = time.monotonic() + (
        backstop_wall_s(clock, timeout_s) if wall_backstop_s is None else wall_backstop_s
    )
    while True:
        if predicate():
            return True
        now = clock.now_s()
        if now >= deadline or time.monotonic() >= wall_end or (stop is not None and stop.is_set()):
            return predicate()
        w = wall_wait_s(clock, deadline - now, cap_s=0.02)
        if cond is not None:
            with cond:
                cond.wait(w)
        elif stop is not None:
            stop.wait(w)
        else:
            threading.Event().wait(w)

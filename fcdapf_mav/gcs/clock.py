"""Vehicle time for the ground station: every timeout, retry and rate follows it.

Under ``--speedup K`` the vehicles live K times faster than the wall clock, so the ground
station's 20 Hz stream, 1 s retries and 30 s timeouts are all measured on this clock, never on the
wall clock. Sources:

* :class:`ScaledClock` - wall time multiplied by a nominal speedup (real vehicles: ``K = 1``);
* :class:`SourceClock` - read from a function, e.g. the in-process emulator's simulated time;
* :class:`TelemetryClock` - follows ``time_boot_ms`` of a vehicle's telemetry, extrapolating at
  most a little past the last sample, so a stalled vehicle stalls the clock too.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Protocol


class Clock(Protocol):
    """Vehicle time since the run start (s) and its conversion to wall waits."""

    speedup: float
    """Nominal vehicle seconds per wall second (used only to size waits)."""

    def now_s(self) -> float:
        """Vehicle time (s) since the run start; monotonic."""
        ...


def wall_wait_s(clock: Clock, dt_vehicle_s: float, cap_s: float = 0.05) -> float:
    """Wall seconds to wait for ``dt_vehicle_s`` of vehicle time, capped so waiters re-check."""
    return max(0.0, min(dt_vehicle_s / clock.speedup, cap_s))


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


class SourceClock:
    """Vehicle time read from ``source()`` (s), shifted so the run starts at 0."""

    def __init__(self, source: Callable[[], float], speedup: float = 1.0) -> None:
        self.speedup = float(speedup)
        self._source = source
        self._t0 = source()

    def now_s(self) -> float:
        return self._source() - self._t0


class TelemetryClock:
    """Vehicle time from telemetry ``time_boot_ms`` of one reference vehicle.

    :meth:`observe` is fed by the links (any thread); the first vehicle observed becomes the
    reference. Between samples the clock runs on at ``speedup`` for at most ``max_extrapolate_s``.
    Before any sample it is a :class:`ScaledClock`.
    """

    def __init__(self, speedup: float = 1.0, max_extrapolate_s: float = 0.25) -> None:
        self.speedup = float(speedup)
        self.max_extrapolate_s = max_extrapolate_s
        self._lock = threading.Lock()
        self._wall0 = time.monotonic()
        self._ref: str | None = None
        self._boot0_s = 0.0
        self._offset_s = 0.0
        self._last_vt = 0.0
        self._last_wall = self._wall0
        self._floor = 0.0

    def observe(self, key: str, time_boot_ms: int) -> None:
        """A telemetry sample of vehicle ``key`` stamped ``time_boot_ms`` arrived now."""
        wall = time.monotonic()
        with self._lock:
            if self._ref is None:
                self._ref = key
                self._boot0_s = time_boot_ms / 1000.0
                self._offset_s = (wall - self._wall0) * self.speedup
            if key != self._ref:
                return
            vt = self._offset_s + time_boot_ms / 1000.0 - self._boot0_s
            if vt >= self._last_vt:
                self._last_vt, self._last_wall = vt, wall

    def now_s(self) -> float:
        wall = time.monotonic()
        with self._lock:
            if self._ref is None:
                t = (wall - self._wall0) * self.speedup
            else:
                ahead = min((wall - self._last_wall) * self.speedup, self.max_extrapolate_s)
                t = self._last_vt + ahead
            self._floor = max(self._floor, t)
            return self._floor


def wait_until(
    clock: Clock,
    predicate: Callable[[], bool],
    timeout_s: float,
    cond: threading.Condition | None = None,
    stop: threading.Event | None = None,
) -> bool:
    """Wait until ``predicate()`` holds or ``timeout_s`` of *vehicle* time pass.

    Wakes on ``cond`` notifications (telemetry arrival) or every few wall milliseconds. Returns
    the final value of ``predicate()``; returns False early if ``stop`` is set.
    """
    deadline = clock.now_s() + timeout_s
    while True:
        if predicate():
            return True
        now = clock.now_s()
        if now >= deadline or (stop is not None and stop.is_set()):
            return predicate()
        w = wall_wait_s(clock, deadline - now, cap_s=0.02)
        if cond is not None:
            with cond:
                cond.wait(w)
        elif stop is not None:
            stop.wait(w)
        else:
            threading.Event().wait(w)

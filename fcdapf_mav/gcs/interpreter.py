"""The Python interpreter tuned for a flight: no thread holds the others off the vehicles.

Two things of CPython stop every thread of the ground station at once, and under a speedup
``K`` each pause is ``K`` times longer in vehicle time, where PX4's offboard loss
(``COM_OF_LOSS_T``, 1 s) counts:

* **the thread switch interval**: a busy thread keeps the GIL up to 5 ms before a link thread
  waiting to send a setpoint gets it. Shortened by ``K`` for the flight (never below
  :data:`MIN_SWITCH_INTERVAL_S`);
* **full garbage collections**: a collection of the oldest generation walks every object the
  process holds (numba, matplotlib, scikit-fuzzy, and in a test process everything pytest has
  loaded): 100-500 ms measured in the test suite's process, enough to lose OFFBOARD at 5x.
  Everything alive when the flight starts is collected once, then frozen out of the collector
  (:func:`gc.freeze`), so the collections during the flight walk only what the flight itself
  allocated. Unfrozen at the end (nested flights in one process: at the end of the last).
"""

from __future__ import annotations

import gc
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

MIN_SWITCH_INTERVAL_S = 0.0002
"""Shortest thread switch interval set under a speedup (s)."""

_lock = threading.Lock()
_flights = 0
_switch_before = 0.0


@contextmanager
def tuned_for_flight(speedup: float) -> Iterator[None]:
    """Within the block: the switch interval shortened by ``speedup`` (when > 1) and the heap
    alive at its start frozen out of the garbage collector; both restored at its end."""
    global _flights, _switch_before
    with _lock:
        if _flights == 0:
            _switch_before = sys.getswitchinterval()
            gc.collect()
            gc.freeze()
        _flights += 1
        if speedup > 1.0:
            sys.setswitchinterval(
                min(sys.getswitchinterval(), max(MIN_SWITCH_INTERVAL_S, _switch_before / speedup))
            )
    try:
        yield
    finally:
        with _lock:
            _flights -= 1
            if _flights == 0:
                sys.setswitchinterval(_switch_before)
                gc.unfreeze()


__all__ = ["MIN_SWITCH_INTERVAL_S", "tuned_for_flight"]

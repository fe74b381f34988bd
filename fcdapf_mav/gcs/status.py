"""Terminal status: a live table per vehicle on a TTY, plain log lines otherwise.

Columns: name, mode, armed, position (map NED, altitude up), distance to slot, link quality, and a
progress line (phase, vehicle time, vehicles in formation). ``--quiet`` shows only the result and
errors; ``--verbose`` adds library debug logging (configured by the CLI).

Link threads, the planning loop and the signal handler all report here at once, so every output
is one ``write`` call of whole lines made under one lock: two threads never interleave mid-line
(``print`` writes the text and the newline separately, and a table redraw is several lines that
must not be split by an event).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TextIO

from fcdapf_mav.gcs.telemetry import VehicleState


@dataclass(frozen=True)
class VehicleRow:
    """One line of the status table."""

    state: VehicleState
    slot_distance_m: float = math.nan


def format_row(row: VehicleRow) -> str:
    """``name  mode  ARMED  N.. E.. alt..  slot d  link q``, fixed widths."""
    s = row.state
    p = s.pos_ned_m
    pos = "      ?      " if not s.has_position else f"N{p[0]:7.1f} E{p[1]:7.1f} alt{-p[2]:6.1f}"
    slot = "   -  " if math.isnan(row.slot_distance_m) else f"{row.slot_distance_m:6.1f}"
    link = "LOST" if s.heartbeats and not s.link_ok else f"{100 * s.link_quality:3.0f}%"
    return (
        f"{s.name:<10.10} {s.mode or '?':<12.12} {'ARMED' if s.armed else 'disarm':<6} "
        f"{pos}  slot {slot} m  link {link}"
    )


class StatusBoard:
    """Prints status at most every ``period_s`` wall seconds (always on :meth:`event`).

    Thread-safe: any thread may call any method; each call's output reaches ``out`` whole.
    """

    def __init__(
        self,
        out: TextIO | None = None,
        quiet: bool = False,
        period_s: float = 0.5,
        plain_period_s: float = 5.0,
    ) -> None:
        self.out = out or sys.stdout
        self.quiet = quiet
        self.tty = bool(getattr(self.out, "isatty", lambda: False)())
        self.period_s = period_s if self.tty else plain_period_s
        self._last = -math.inf
        self._lines = 0
        self._lock = threading.Lock()

    def event(self, text: str) -> None:
        """A one-off line (phase change, warning); shown unless quiet."""
        if self.quiet:
            return
        self._emit([text])

    def result(self, text: str) -> None:
        """The final line: shown even when quiet."""
        self._emit([text])

    def update(self, phase: str, t_s: float, rows: Sequence[VehicleRow], in_formation: int) -> None:
        """Redraw the table (TTY) or print one compact line per vehicle (not a TTY)."""
        if self.quiet:
            return
        now = time.monotonic()
        with self._lock:
            if now - self._last < self.period_s:
                return
            self._last = now
        head = f"[{phase}] t={t_s:7.1f} s  in formation {in_formation}/{len(rows)}"
        if self.tty:
            self._emit([head, *(format_row(r) for r in rows)], table=True)
        else:
            compact = (f"{r.state.name} {r.state.mode} d={r.slot_distance_m:.1f}" for r in rows)
            self._emit(["  |  ".join([head, *compact])])

    def _emit(self, lines: Sequence[str], table: bool = False) -> None:
        """Write ``lines`` in one call under the lock, first clearing a live table (TTY); a
        ``table`` stays on screen until the next output replaces it."""
        body = "".join(line + "\n" for line in lines)
        with self._lock:
            clear = f"\x1b[{self._lines}F\x1b[J" if self.tty and self._lines else ""
            self.out.write(clear + body)
            self.out.flush()
            self._lines = len(lines) if table else 0

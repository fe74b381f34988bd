"""Terminal status: a live table per vehicle on a TTY, plain log lines otherwise.

Columns: name, mode, armed, position (map NED, altitude up), distance to slot, link quality, and a
progress line (phase, vehicle time, vehicles in formation). ``--quiet`` shows only the result and
errors; ``--verbose`` adds library debug logging (configured by the CLI).
"""

from __future__ import annotations

import math
import sys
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
    """Prints status at most every ``period_s`` wall seconds (always on :meth:`event`)."""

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

    def event(self, text: str) -> None:
        """A one-off line (phase change, warning); shown unless quiet."""
        if self.quiet:
            return
        self._clear()
        print(text, file=self.out, flush=True)

    def result(self, text: str) -> None:
        """The final line: shown even when quiet."""
        self._clear()
        print(text, file=self.out, flush=True)

    def update(self, phase: str, t_s: float, rows: Sequence[VehicleRow], in_formation: int) -> None:
        """Redraw the table (TTY) or print one compact line per vehicle (not a TTY)."""
        if self.quiet:
            return
        now = time.monotonic()
        if now - self._last < self.period_s:
            return
        self._last = now
        head = f"[{phase}] t={t_s:7.1f} s  in formation {in_formation}/{len(rows)}"
        lines = [head, *(format_row(r) for r in rows)]
        if self.tty:
            self._clear()
            self.out.write("\n".join(lines) + "\n")
            self.out.flush()
            self._lines = len(lines)
        else:
            print(
                "  |  ".join(
                    [
                        head,
                        *(f"{r.state.name} {r.state.mode} d={r.slot_distance_m:.1f}" for r in rows),
                    ]
                ),
                file=self.out,
                flush=True,
            )

    def _clear(self) -> None:
        if self.tty and self._lines:
            self.out.write(f"\x1b[{self._lines}F\x1b[J")
            self._lines = 0

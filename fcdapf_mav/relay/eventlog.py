"""The relay's event log: one JSON object per line, and the most recent events in memory.

Every line has ``event``, ``t_wall_s`` (seconds since the relay started, monotonic clock),
``t_unix_s`` (to line up with a .tlog) and, where a link is concerned, ``link`` and
``t_vehicle_s`` (that link's vehicle time from ``time_boot_ms``, null until heard). See
docs/relay.md for the fields of each event.
"""

from __future__ import annotations

import json
import logging
import time
from collections import deque
from pathlib import Path
from typing import Any, TextIO

from fcdapf_mav.relay.errors import RelayConfigError

log = logging.getLogger(__name__)


class EventLog:
    """Writes events to ``path`` (if any) and keeps the last ``keep`` in memory.

    Not thread-safe by itself: the relay calls it with its lock held."""

    def __init__(self, path: Path | None, keep: int) -> None:
        self.path = path
        self._recent: deque[dict[str, Any]] = deque(maxlen=keep)
        self._file: TextIO | None = None
        self._t0_mono = 0.0
        self._t0_unix = 0.0
        self.written = 0

    def open(self, t0_mono: float) -> None:
        """Start the clock at ``t0_mono`` and open the file (truncating it)."""
        self._t0_mono = t0_mono
        self._t0_unix = time.time() - (time.monotonic() - t0_mono)
        if self.path is not None:
            try:
                self._file = self.path.open("w", encoding="utf-8")
            except OSError as exc:
                reason = exc.strerror or str(exc)
                raise RelayConfigError(
                    "events", str(self.path), f"a writable file path ({reason})"
                ) from None

    def emit(self, now_mono: float, event: str, **fields: Any) -> dict[str, Any]:
        """Record one event at monotonic time ``now_mono``; returns the record."""
        dt = now_mono - self._t0_mono
        record = {
            "event": event,
            "t_wall_s": round(dt, 6),
            "t_unix_s": round(self._t0_unix + dt, 6),
        }
        record.update(fields)
        self._recent.append(record)
        if self._file is not None:
            self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
            self.written += 1
        return record

    def recent(self) -> list[dict[str, Any]]:
        """Copies of the events kept in memory, oldest first."""
        return [dict(r) for r in self._recent]

    def flush(self) -> None:
        if self._file is not None:
            try:
                self._file.flush()
            except OSError as exc:  # a full disk must not stop the relay
                log.warning("event log %s: %s", self.path, exc)

    def close(self) -> None:
        if self._file is not None:
            self.flush()
            self._file.close()
            self._file = None

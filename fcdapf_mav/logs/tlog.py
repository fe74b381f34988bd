"""The ``.tlog`` format: records of an 8-byte big-endian Unix time (µs) + one raw MAVLink packet.

This is what QGroundControl and MAVProxy write (``mav.tlog``) and what
``mavutil.mavlink_connection``, ``mavlogdump.py`` and MAVExplorer read. Timestamps here are
*vehicle time*: the wall-clock epoch at the start of the run plus the vehicle time elapsed since
then, so a run sped up K times produces the same log as the real-time run, only written faster.

Crash safety: records are assembled whole in memory and handed to the operating system in one
``os.write`` per flush, on an unbuffered file, so a crash loses at most the last flush interval and
never leaves half a record behind.
"""

from __future__ import annotations

import logging
import os
import struct
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

logger = logging.getLogger(__name__)

_STAMP = struct.Struct(">Q")

MAVLINK_V1_MAGIC = mavlink.PROTOCOL_MARKER_V1
MAVLINK_V2_MAGIC = mavlink.PROTOCOL_MARKER_V2
_V1_MIN_FRAME = mavlink.HEADER_LEN_V1 + 2  # header (start byte included) + CRC, no payload
_V2_MIN_FRAME = mavlink.HEADER_LEN_V2 + 2


class TlogError(RuntimeError):
    """A ``.tlog`` could not be written or read; the message names the file."""


def is_mavlink_packet(raw: bytes) -> bool:
    """True if ``raw`` starts like a MAVLink 1 or 2 frame and is at least a minimal frame long."""
    if len(raw) < _V1_MIN_FRAME:
        return False
    if raw[0] == MAVLINK_V2_MAGIC:
        return len(raw) >= _V2_MIN_FRAME + raw[1]
    if raw[0] == MAVLINK_V1_MAGIC:
        return len(raw) >= _V1_MIN_FRAME + raw[1]
    return False


class TlogWriter:
    """Append MAVLink packets to a ``.tlog``; thread-safe, one instance shared by every link.

    Args:
        path: file to create (parent folders are created on :meth:`open`).
        start_epoch_s: Unix time (s) of vehicle time ``t_s = 0``; default: the wall clock at
            :meth:`open`.
        flush_interval_s: wall seconds between flushes to the operating system.
        flush_bytes: flush early when this many bytes are pending.

    The constructor touches no file; :meth:`open` does. Use as a context manager.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        start_epoch_s: float | None = None,
        flush_interval_s: float = 0.25,
        flush_bytes: int = 64 * 1024,
    ) -> None:
        if flush_interval_s <= 0:
            raise ValueError(f"flush_interval_s must be > 0 s, got {flush_interval_s}")
        self.path = Path(path)
        self.start_epoch_s = start_epoch_s
        self.flush_interval_s = flush_interval_s
        self.flush_bytes = flush_bytes
        self._lock = threading.Lock()
        self._pending = bytearray()
        self._fd: int | None = None
        self._epoch_us: int | None = None
        """``start_epoch_s`` in whole microseconds, fixed by :meth:`open`."""
        self._last_flush_wall = 0.0
        self.records_written = 0
        self.bytes_written = 0

    @property
    def is_open(self) -> bool:
        """True between :meth:`open` and :meth:`close`."""
        return self._fd is not None

    def open(self) -> TlogWriter:
        """Create the file (truncating an old one) and fix the start epoch if not given."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            raise TlogError(f"cannot create tlog {self.path}: {exc}") from exc
        if self.start_epoch_s is None:
            self.start_epoch_s = time.time()
        self._epoch_us = round(self.start_epoch_s * 1e6)
        self._last_flush_wall = time.monotonic()
        return self

    def stamp_us(self, t_s: float) -> int:
        """Unix time (µs) of vehicle time ``t_s`` (s since the run start): the epoch's whole
        microsecond plus ``t_s`` rounded to one, so the stamps of two runs of one flight differ
        by a constant (rounding the sum would depend on the epoch's fraction of a µs)."""
        assert self._epoch_us is not None, "open() first"
        return self._epoch_us + round(t_s * 1e6)

    def write(self, raw: bytes, t_s: float) -> None:
        """Queue one raw MAVLink packet seen or sent at vehicle time ``t_s`` (s since run start).

        A no-op after :meth:`close` (links may still be draining while the run shuts down).
        """
        self.write_many([raw], t_s)

    def write_many(self, raws: list[bytes], t_s: float) -> None:
        """Queue raw MAVLink packets all seen at vehicle time ``t_s``, in order, as
        :meth:`write` would one by one: under one acquisition of the writer's lock, which a
        hundred link threads otherwise queue on for every frame they receive."""
        for raw in raws:
            if not is_mavlink_packet(raw):
                raise TlogError(f"not a MAVLink packet ({len(raw)} bytes, first {raw[:1].hex()!r})")
        with self._lock:
            if self._fd is None:
                return
            stamp = _STAMP.pack(self.stamp_us(t_s))
            for raw in raws:
                self._pending += stamp
                self._pending += raw
            self.records_written += len(raws)
            now = time.monotonic()
            if (
                len(self._pending) >= self.flush_bytes
                or now - self._last_flush_wall >= self.flush_interval_s
            ):
                self._flush_locked(now)

    def flush(self) -> None:
        """Hand every whole pending record to the operating system."""
        with self._lock:
            self._flush_locked(time.monotonic())

    def _flush_locked(self, now: float) -> None:
        self._last_flush_wall = now
        if self._fd is None or not self._pending:
            return
        view = memoryview(bytes(self._pending))
        self._pending.clear()
        while view:
            n = os.write(self._fd, view)
            self.bytes_written += n
            view = view[n:]

    def close(self) -> None:
        """Flush, fsync and close; idempotent."""
        with self._lock:
            if self._fd is None:
                return
            self._flush_locked(time.monotonic())
            try:
                os.fsync(self._fd)
            except OSError:  # e.g. a pipe or a file system without fsync
                logger.debug("fsync failed on %s", self.path)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> TlogWriter:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class TlogRecord:
    """One decoded record: Unix time (s) from the record header and the pymavlink message."""

    t_unix_s: float
    msg: Any


def read_tlog(path: str | os.PathLike[str]) -> Iterator[TlogRecord]:
    """Decode every MAVLink message of a ``.tlog`` with pymavlink, in file order.

    Uses ``mavutil.mavlink_connection(path)``, i.e. exactly what ``mavlogdump.py`` does, so
    anything this reads MAVProxy reads too. ``BAD_DATA`` (a corrupt or truncated tail) is skipped.
    """
    from pymavlink import mavutil

    p = Path(path)
    if not p.is_file():
        raise TlogError(f"no such tlog: {p}")
    conn = mavutil.mavlink_connection(str(p), dialect="ardupilotmega")
    try:
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                break
            if msg.get_type() == "BAD_DATA":
                continue
            yield TlogRecord(float(msg._timestamp), msg)
    finally:
        conn.close()

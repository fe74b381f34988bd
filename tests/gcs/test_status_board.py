"""The terminal status board: many threads writing at once never interleave within a line.

Real streams only: an OS pipe (what a redirected ``fcdapf-gcs`` writes to) and a pseudo-terminal
(what a person's terminal is), each drained by a reader thread, opened unbuffered the way
``python -u`` or ``PYTHONUNBUFFERED=1`` open ``sys.stdout``: every ``write`` call is one system
call, during which another thread runs. ``print`` writes the text and the newline in two calls,
which is how ``green: armed; taking off to 10 mblue: armed; ...`` came about. The thread switch
interval is made tiny so threads switch between any two writes an implementation makes.
"""

from __future__ import annotations

import io
import os
import re
import sys
import threading
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from fcdapf_mav.gcs.status import StatusBoard, VehicleRow
from fcdapf_mav.gcs.telemetry import VehicleState

THREADS = 12
LINES_PER_THREAD = 300
ANSI = re.compile(r"\x1b\[[0-9]*[A-Za-z]")


@pytest.fixture
def busy_switching() -> Iterator[None]:
    """Switch threads every microsecond (default 5 ms) while the test runs."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        yield
    finally:
        sys.setswitchinterval(old)


def _unbuffered(fd: int) -> io.TextIOWrapper:
    """A text stream on ``fd`` as ``python -u`` makes ``sys.stdout``: no buffer at all."""
    return io.TextIOWrapper(io.FileIO(fd, "w"), encoding="utf-8", write_through=True)


def _drain(fd: int, sink: bytearray) -> threading.Thread:
    def run() -> None:
        while True:
            try:
                chunk = os.read(fd, 65536)
            except OSError:  # a pty reports EIO once the writer side is closed
                return
            if not chunk:
                return
            sink.extend(chunk)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def _hammer(board: StatusBoard, extra: Callable[[int], None] | None = None) -> None:
    """``THREADS`` threads each writing ``LINES_PER_THREAD`` events, started together."""
    go = threading.Barrier(THREADS + (1 if extra else 0))

    def writer(k: int) -> None:
        go.wait()
        for j in range(LINES_PER_THREAD):
            board.event(f"vehicle{k:02d}: event {j:04d} armed; taking off to 10 m")

    def other() -> None:
        go.wait()
        for j in range(LINES_PER_THREAD):
            extra(j)

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(THREADS)]
    if extra:
        threads.append(threading.Thread(target=other))
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
        assert not t.is_alive(), "a writer thread hung"


def _expected_events() -> set[str]:
    return {
        f"vehicle{k:02d}: event {j:04d} armed; taking off to 10 m"
        for k in range(THREADS)
        for j in range(LINES_PER_THREAD)
    }


def _rows() -> list[VehicleRow]:
    rows = []
    for k, name in enumerate(("green", "yellow", "blue")):
        st = VehicleState(
            name=name,
            autopilot=mavlink.MAV_AUTOPILOT_PX4,
            base_mode=mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            custom_mode=mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD << 16,
            heartbeats=3,
            link_ok=True,
            pos_ned_m=np.array([10.0 * k, 5.0, -10.0]),
        )
        rows.append(VehicleRow(st, slot_distance_m=2.5 * k))
    return rows


def test_events_from_many_threads_arrive_as_whole_lines_on_a_pipe(busy_switching) -> None:
    r, w = os.pipe()
    out = _unbuffered(w)
    got = bytearray()
    reader = _drain(r, got)
    board = StatusBoard(out=out, plain_period_s=0.0)
    assert not board.tty
    rows = _rows()
    _hammer(board, extra=lambda j: board.update("plan", 0.1 * j, rows, 1))
    out.close()
    reader.join(timeout=30)
    os.close(r)
    lines = got.decode().split("\n")
    assert lines[-1] == ""  # the stream ends with a whole line
    lines = lines[:-1]
    events = [ln for ln in lines if ln.startswith("vehicle")]
    plain = [ln for ln in lines if ln.startswith("[plan]")]
    assert len(events) + len(plain) == len(lines), "a line that is neither an event nor a status"
    assert len(events) == THREADS * LINES_PER_THREAD
    assert set(events) == _expected_events()  # each exactly once (the count above), none torn
    assert len(plain) == LINES_PER_THREAD
    for ln in plain:
        assert re.fullmatch(
            r"\[plan\] t= *[0-9.]+ s  in formation 1/3  \|  green OFFBOARD d=0\.0  \|  "
            r"yellow OFFBOARD d=2\.5  \|  blue OFFBOARD d=5\.0",
            ln,
        ), ln


def test_a_live_table_is_never_split_by_an_event_on_a_terminal(busy_switching) -> None:
    master, slave = os.openpty()
    out = _unbuffered(slave)
    got = bytearray()
    reader = _drain(master, got)
    board = StatusBoard(out=out, period_s=0.0)
    assert board.tty
    rows = _rows()
    _hammer(board, extra=lambda j: board.update("plan", 0.1 * j, rows, 1))
    board.result("DONE")
    out.close()
    reader.join(timeout=30)
    os.close(master)
    text = ANSI.sub("", got.decode().replace("\r\n", "\n"))
    lines = text.split("\n")[:-1]
    assert lines[-1] == "DONE"
    events = [ln for ln in lines if ln.startswith("vehicle")]
    assert len(events) == THREADS * LINES_PER_THREAD
    assert set(events) == _expected_events()
    heads = [k for k, ln in enumerate(lines) if ln.startswith("[plan]")]
    assert len(heads) == LINES_PER_THREAD
    for k in heads:
        block = lines[k + 1 : k + 4]
        assert [b.split()[0] for b in block] == ["green", "yellow", "blue"], block
        assert all("OFFBOARD" in b and "ARMED" in b for b in block)
    assert len(heads) * 4 + len(events) + 1 == len(lines)


def test_quiet_board_prints_only_the_result() -> None:
    r, w = os.pipe()
    out = os.fdopen(w, "w", encoding="utf-8")
    got = bytearray()
    reader = _drain(r, got)
    board = StatusBoard(out=out, quiet=True, plain_period_s=0.0)
    board.event("green: armed")
    board.update("plan", 1.0, _rows(), 0)
    board.result("FAILED: link lost")
    out.close()
    reader.join(timeout=30)
    os.close(r)
    assert got.decode() == "FAILED: link lost\n"

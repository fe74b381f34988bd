"""What the long-running command-line tools (``fcdapf-sitl``, ``fcdapf-relay``, ``fcdapf-sweep``)
do alike around their work, written once so that they behave alike: numeric arguments are checked
by the same argparse types (:func:`integer`, :func:`number`), argparse's exit code comes
back as a return value (``main()`` is called in-process by tests and must not raise
``SystemExit``), logging follows ``--log-level``, and SIGINT / SIGTERM become a stop request whose
handlers are put back when the run ends (a caller's own handlers survive a run); a service
(the emulator, the relay) is started, run and stopped with one rule for its exit code.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from types import FrameType
from typing import Protocol

LOG_FORMAT = "%(asctime)s %(levelname)s %(message)s"
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

SignalHandler = Callable[[int, FrameType | None], None]


def _range_text(low: float | None, high: float | None, low_open: bool) -> str:
    if high is None:
        return f"{'>' if low_open else '>='} {low:g}"
    if low is None:
        return f"<= {high:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}]"


def integer(
    low: int | None = None, high: int | None = None, what: str = ""
) -> Callable[[str], int]:
    """An argparse type: an integer in ``[low, high]`` (a bound of ``None`` is open); ``what``
    names the argument's meaning in the error (``'x' is not an integer (a port)``)."""
    tail = f" ({what})" if what else ""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer{tail}") from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(
                f"{value} is not {_range_text(low, high, False)}{tail}"
            )
        return value

    return parse


def number(
    low: float | None = None, high: float | None = None, what: str = "", *, low_open: bool = False
) -> Callable[[str], float]:
    """An argparse type: a finite number in ``[low, high]`` (``(low, high]`` if ``low_open``; a
    bound of ``None`` is open); ``what`` as in :func:`integer`."""
    tail = f" ({what})" if what else ""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number{tail}") from None
        below = low is not None and (value <= low if low_open else value < low)
        if not math.isfinite(value) or below or (high is not None and value > high):
            raise argparse.ArgumentTypeError(
                f"{value:g} is not {_range_text(low, high, low_open)}{tail}"
            )
        return value

    return parse


class Service(Protocol):
    """What ``serve`` runs: the emulator, the relay."""

    def start(self) -> None: ...

    def stop(self) -> None: ...


def parse_command_line(
    parser: argparse.ArgumentParser, argv: Sequence[str] | None
) -> argparse.Namespace | int:
    """The parsed arguments with logging set to their ``log_level``; or, when argparse gave up
    (bad argument, ``--help``) after printing why, the exit code it chose."""
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else 2
    logging.basicConfig(level=getattr(logging, args.log_level), format=LOG_FORMAT)
    return args


@contextmanager
def signals_handled(handler: SignalHandler) -> Iterator[None]:
    """``handler`` for SIGINT and SIGTERM while the block runs; the previous handlers after."""
    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


@contextmanager
def stop_on_signal(log: logging.Logger) -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM (logged on ``log``) while the block runs: the tool
    stops in its own time, between its steps, instead of being torn down mid-send."""
    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        log.info("signal %d: stopping", signum)
        stop.set()

    with signals_handled(on_signal):
        yield stop


def serve(
    prog: str,
    service: Service,
    error: type[Exception],
    log: logging.Logger,
    run: Callable[[threading.Event], None],
) -> int:
    """Start ``service``, ``run`` it (given the stop event SIGINT / SIGTERM set) and stop it,
    also after a failure. Returns the exit code: 0, or 1 when starting, running or stopping
    raised ``error`` (printed as ``prog: error: ...``; anything else is a bug and propagates)."""
    code = 0
    with stop_on_signal(log) as stop:
        try:
            service.start()
            run(stop)
        except error as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            code = 1
    try:
        service.stop()
    except error as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = 1
    return code

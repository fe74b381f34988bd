"""``fcdapf-gcs``: fly a mission file, or export a run's log.

Usage::

    fcdapf-gcs --mission missions/v_formation.yaml [--speedup K|max] [--wall-clock] [-q | -v]
    fcdapf-gcs --mission M --check          # validate only, contact nothing
    fcdapf-gcs export RUN_DIR_OR_TLOG [--mission M]
    fcdapf-gcs traffic --mission M [--speedup K]   # play the moving obstacles as ADS-B (SITL)

Time with the built-in emulator: lockstep by default. The emulator's clock moves only when the
ground station has handled everything, and ``--speedup K`` caps it at K x the wall clock: a
speed-up the machine cannot hold is absorbed (vehicle time waits), never lost as a failsafe, and
every K flies the same flight, bit for bit (``max``: as fast as the work). ``--wall-clock`` lets
the emulator run on its own like a real vehicle, up to :data:`WALL_CLOCK_MAX_SPEEDUP`. The speed-up
achieved is printed at the end and written to ``summary.json`` (``run``).

Exit codes: 0 mission flown (formation reached, vehicles landed or holding); 1 the run stopped
early, or a vehicle dropped out of the formation (refusal, timeout, link loss, disarm...: the
message names the vehicle and why; every vehicle was made safe); 2 invalid mission or arguments,
or an endpoint in use by another program (no vehicle contacted); 130 interrupted (Ctrl-C /
SIGTERM, after an orderly stop; a second Ctrl-C sends one more land command to each vehicle and
stops waiting).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import queue
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fcdapf_mav.logs.context import ExportContext

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130
WALL_CLOCK_MAX_SPEEDUP = 8.0
"""``--wall-clock`` refuses a higher speed-up: free-running on two cores the setpoint interval kept
its p99 at 70-80 ms at 8x, reached 200 ms at 16x (three setpoints in a row missed), and the
links were lost at 40x (benchmarks/bench_gcs.py, its wall-clock ladder)."""
MAX_PACE_OUTSIDE_PLANNING = 12.0
"""``--speedup max`` with MAVSDK links or a traffic link: their lockstep paces the phases
outside planning (MAVSDK's own timers run on wall time) at this speed-up."""


def parse_speedup(text: str) -> float:
    """``--speedup``: a number > 0, or ``max`` (inf)."""
    if text.strip().lower() == "max":
        return math.inf
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0 or 'max', got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a number > 0 or 'max', got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of the flying command."""
    p = argparse.ArgumentParser(
        prog="fcdapf-gcs",
        description="Fly a mission file: plan the formation and stream offboard setpoints over "
        "MAVLink (the built-in emulator when the mission names no connections).",
        epilog="Also: 'fcdapf-gcs export RUN_DIR_OR_TLOG [--mission M]' rebuilds CSV, summary "
        "and plot from a .tlog; 'fcdapf-gcs traffic --mission M --speedup K' plays the "
        "mission's moving obstacles as ADS-B reports to its traffic link (SITL). "
        "Exit codes: 0 flown, 1 stopped early or a vehicle dropped out "
        "(the message names the vehicle and why), 2 invalid mission or arguments or a port in "
        "use, 130 interrupted (Ctrl-C: orderly stop; twice: land now, stop waiting).",
    )
    p.add_argument("--mission", required=True, help="mission YAML file")
    p.add_argument(
        "--speedup",
        type=parse_speedup,
        default=None,
        metavar="K|max",
        help="built-in emulator: at most K vehicle seconds per wall second (default 1); "
        "vehicle time waits for the ground station when it cannot keep up, so every K flies "
        "the same flight; 'max': as fast as the machine allows",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="the same as --speedup max (lockstep is how the built-in emulator always runs, "
        "unless --wall-clock)",
    )
    p.add_argument(
        "--wall-clock",
        action="store_true",
        help="built-in emulator: its clock runs on its own at K x real time, as a real "
        "vehicle's, whatever the ground station does (not deterministic; K at most "
        f"{WALL_CLOCK_MAX_SPEEDUP:g})",
    )
    p.add_argument(
        "--emulator-process",
        action="store_true",
        help="built-in emulator: run it in a process of its own, on its own clock at K x real "
        "time (implies --wall-clock; the ground station keeps its core, as with external "
        "vehicles): what many vehicles need, e.g. missions/v_formation_100.yaml",
    )
    p.add_argument("--run-dir", help="write the run here instead of <log.dir>/<timestamp>/")
    p.add_argument("--check", action="store_true", help="validate the mission and exit")
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="only the result and errors")
    g.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def mission_export_context(path: str) -> ExportContext:
    """What a log export may know from a mission file (names, slots, map, obstacles); raises
    :class:`~fcdapf_mav.gcs.mission.MissionError` (a ``ValueError``)."""
    from fcdapf_mav.gcs.mission import load_mission

    mission = load_mission(path)
    ctx = mission.export_context()
    return ctx if ctx.mission_name else dataclasses.replace(ctx, mission_name=mission.name)


def log_main(argv: Sequence[str] | None = None) -> int:
    """``fcdapf-log`` (and ``fcdapf-gcs export``): the log export, with missions read here."""
    from fcdapf_mav.logs import cli as log_cli

    return log_cli.main(argv, mission_context=mission_export_context)


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] == "export":
        return log_main(args_list)
    if args_list and args_list[0] == "traffic":
        from fcdapf_mav.gcs import traffic_source

        return traffic_source.main(args_list[1:])
    try:
        args = build_parser().parse_args(args_list)
    except SystemExit as exc:
        return EXIT_INVALID if exc.code else EXIT_OK
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.ERROR if args.quiet else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if args.emulator_process:
        args.wall_clock = True  # its own process, its own clock: no lockstep across processes
    if args.lockstep and args.wall_clock:
        print(
            "fcdapf-gcs: --lockstep and --wall-clock (or --emulator-process, which runs on "
            "its own clock) exclude each other",
            file=sys.stderr,
        )
        return EXIT_INVALID
    speedup = args.speedup if args.speedup is not None else math.inf if args.lockstep else 1.0
    if args.wall_clock and speedup > WALL_CLOCK_MAX_SPEEDUP:
        asked = "max" if math.isinf(speedup) else f"{speedup:g}"
        print(
            f"fcdapf-gcs: --wall-clock at --speedup {asked} is more than this "
            f"machine class holds (at most {WALL_CLOCK_MAX_SPEEDUP:g}: beyond it the emulator "
            "outruns the ground station and the vehicles fail safe); without --wall-clock any "
            "--speedup flies, vehicle time waiting for the ground station",
            file=sys.stderr,
        )
        return EXIT_INVALID

    from fcdapf_mav.gcs.mission import MissionError, load_mission

    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        print(f"fcdapf-gcs: invalid mission: {exc}", file=sys.stderr)
        return EXIT_INVALID
    if args.check:
        print(
            f"{args.mission}: valid ({len(mission.vehicles)} vehicles, "
            f"{'built-in emulator' if mission.uses_emulator else 'external vehicles'})"
        )
        return EXIT_OK
    if not mission.uses_emulator:
        if args.lockstep or args.wall_clock or math.isinf(speedup):
            print(
                "fcdapf-gcs: --lockstep, --wall-clock, --emulator-process and --speedup max "
                "need the built-in emulator (the mission names vehicle connections)",
                file=sys.stderr,
            )
            return EXIT_INVALID
        if speedup != 1.0:
            print(
                "fcdapf-gcs: note: --speedup only paces the built-in emulator; external "
                "vehicles set their own speed (the ground station follows their time_boot_ms)",
                file=sys.stderr,
            )

    from fcdapf_mav.gcs.runner import Runner
    from fcdapf_mav.gcs.status import StatusBoard

    status = StatusBoard(quiet=args.quiet)
    lockstep = mission.uses_emulator and not args.wall_clock
    runner = Runner(
        mission,
        speedup=MAX_PACE_OUTSIDE_PLANNING if math.isinf(speedup) else speedup,
        run_dir=Path(args.run_dir) if args.run_dir else None,
        status=status,
        lockstep=lockstep,
        pace=lockstep and not math.isinf(speedup),
        emulator_process=args.emulator_process,
    )

    # A signal handler runs on the main thread between two bytecodes, maybe inside a lock the
    # main thread holds (the status board's, a link's): taking one there deadlocks the stop.
    # So the handler only queues the signal (SimpleQueue.put is safe in a handler) and a
    # thread of its own prints the notice and interrupts the run.
    signals: queue.SimpleQueue[int | None] = queue.SimpleQueue()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        signals.put(signum)

    def handle_signals() -> None:
        while (signum := signals.get()) is not None:
            name = signal.Signals(signum).name
            if runner.interrupts:
                status.event(f"signal {name} again: land commands sent, not waiting any more")
            else:
                status.event(f"signal {name}: orderly stop (again to stop waiting)")
            runner.interrupt()

    handler = threading.Thread(target=handle_signals, name="signals", daemon=True)
    handler.start()
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        result = runner.run()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        signals.put(None)
        handler.join(timeout=5.0)
    first = result.first_formed_s
    tail = f"run folder {result.run_dir}"
    x = result.span.achieved_speedup
    if x is not None and mission.uses_emulator:
        asked = "max" if math.isinf(speedup) else f"{speedup:g}x"
        tail = (
            f"{result.span.vehicle_s:.1f} s of vehicle time in {result.span.wall_s:.1f} s "
            f"({x:.1f}x, asked {asked}); {tail}"
        )
    if result.ok:
        status.result(
            f"OK: formation first formed after {first:.1f} s of planning (vehicle time), "
            f"min separation {result.min_separation_m:.2f} m; {tail}"
        )
        return EXIT_OK
    status.result(f"FAILED: {result.reason}; {tail}")
    print(f"fcdapf-gcs: {result.reason}", file=sys.stderr)
    if result.invalid:
        return EXIT_INVALID
    return EXIT_INTERRUPTED if "interrupted" in result.reason else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())

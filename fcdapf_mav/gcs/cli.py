"""``fcdapf-gcs``: fly a mission file, or export a run's log.

Usage::

    fcdapf-gcs --mission missions/v_formation.yaml [--speedup K] [--lockstep] [--quiet | --verbose]
    fcdapf-gcs --mission M --check          # validate only, contact nothing
    fcdapf-gcs export RUN_DIR_OR_TLOG [--mission M]

Exit codes: 0 mission flown (formation reached, vehicles landed or holding); 1 the run stopped
early (refusal, timeout, link loss: the message names the vehicle and why; every vehicle was made
safe); 2 invalid mission or arguments (no vehicle contacted); 130 interrupted (Ctrl-C / SIGTERM,
after an orderly stop).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of the flying command."""
    p = argparse.ArgumentParser(
        prog="fcdapf-gcs",
        description="Fly a mission file: plan the formation and stream offboard setpoints over "
        "MAVLink (the built-in emulator when the mission names no connections).",
        epilog="Also: 'fcdapf-gcs export RUN_DIR_OR_TLOG [--mission M]' rebuilds CSV, summary "
        "and plot from a .tlog. Exit codes: 0 flown, 1 stopped early (the message names the "
        "vehicle and why), 2 invalid mission or arguments, 130 interrupted.",
    )
    p.add_argument("--mission", required=True, help="mission YAML file")
    p.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        help="vehicle seconds per wall second for the built-in emulator (default 1)",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="built-in emulator only: the planning loop steps the emulator's clock "
        "(deterministic, as fast as the machine allows; --speedup paces the other phases)",
    )
    p.add_argument("--run-dir", help="write the run here instead of <log.dir>/<timestamp>/")
    p.add_argument("--check", action="store_true", help="validate the mission and exit")
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="only the result and errors")
    g.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] == "export":
        from fcdapf_mav.logs import cli as log_cli

        return log_cli.main(args_list)
    try:
        args = build_parser().parse_args(args_list)
    except SystemExit as exc:
        return EXIT_INVALID if exc.code else EXIT_OK
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.ERROR if args.quiet else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if not args.speedup > 0:
        print(f"fcdapf-gcs: --speedup must be > 0, got {args.speedup}", file=sys.stderr)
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
    if not mission.uses_emulator and args.speedup != 1.0:
        print(
            "fcdapf-gcs: note: --speedup only paces the built-in emulator; external vehicles "
            "set their own speed (the ground station follows their time_boot_ms)",
            file=sys.stderr,
        )

    if args.lockstep and not mission.uses_emulator:
        print(
            "fcdapf-gcs: --lockstep needs the built-in emulator (the mission names connections)",
            file=sys.stderr,
        )
        return EXIT_INVALID

    from fcdapf_mav.gcs.runner import Runner
    from fcdapf_mav.gcs.status import StatusBoard

    status = StatusBoard(quiet=args.quiet)
    runner = Runner(
        mission,
        speedup=args.speedup,
        run_dir=Path(args.run_dir) if args.run_dir else None,
        status=status,
        lockstep=args.lockstep,
    )

    def on_signal(signum: int, frame: FrameType | None) -> None:
        status.event(f"signal {signal.Signals(signum).name}: orderly stop (hold, then land)")
        runner.interrupt()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        result = runner.run()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    ttf = result.time_to_formation_s
    tail = f"run folder {result.run_dir}"
    if result.ok:
        status.result(
            f"OK: formation reached in {ttf:.1f} s (vehicle time), min separation "
            f"{result.min_separation_m:.2f} m; {tail}"
        )
        return EXIT_OK
    status.result(f"FAILED: {result.reason}; {tail}")
    print(f"fcdapf-gcs: {result.reason}", file=sys.stderr)
    return EXIT_INTERRUPTED if "interrupted" in result.reason else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())

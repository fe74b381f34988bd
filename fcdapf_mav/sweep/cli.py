"""``fcdapf-sweep``: run a sweep of generated scenarios on Dask, and report on it.

    fcdapf-sweep run SPEC.yaml --out DIR [--workers N | --scheduler tcp://HOST:PORT]
                     [--no-progress] [--flush-every ROWS] [--mavlink-logs tlog|all|none]
    fcdapf-sweep report DIR [--doc docs/sweep.md] [--figures docs/figures/sweep]
    fcdapf-sweep scenario SPEC.yaml INDEX        # print generated scenario INDEX as mission YAML

Exit codes: 0 done, 1 some runs failed or were lost, 2 bad input (spec, folder), 130 stopped by
Ctrl-C / SIGTERM (the results gathered so far are on disk: run the same command to resume).
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from pathlib import Path
from types import FrameType

import yaml

from fcdapf_mav.cli_common import signals_handled
from fcdapf_mav.sweep.errors import SweepError
from fcdapf_mav.sweep.spec import load_spec

logger = logging.getLogger(__name__)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fcdapf-sweep", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run (or resume) a sweep")
    run.add_argument("spec", type=Path, help="sweep spec (YAML)")
    run.add_argument("--out", type=Path, required=True, help="output folder (Parquet + manifest)")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local-cluster workers (default: every core)")
    where.add_argument("--scheduler", help="address of a Dask scheduler, tcp://HOST:PORT")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument(
        "--flush-every", type=int, default=100, help="rows per Parquet part (default 100)"
    )
    run.add_argument(
        "--mavlink-logs",
        choices=("tlog", "all", "none"),
        default="tlog",
        help="what each MAVLink run keeps in DIR/mavlink/SCENARIO/ALGORITHM: its .tlog "
        "(default), the .tlog with CSV, summary and plot, or nothing",
    )
    rep = sub.add_parser("report", help="write docs/sweep.md and figures from a sweep folder")
    rep.add_argument("dir", type=Path, help="the sweep folder (the --out of run)")
    rep.add_argument(
        "--doc",
        type=Path,
        default=Path("docs/sweep.md"),
        help="the page to write (default: %(default)s)",
    )
    rep.add_argument(
        "--figures",
        type=Path,
        default=None,
        help="folder of the figures (default: <doc dir>/figures)",
    )
    one = sub.add_parser("scenario", help="print one generated scenario as mission YAML")
    one.add_argument("spec", type=Path, help="sweep spec (YAML)")
    one.add_argument("index", type=int, help="scenario index (0-based, as in the run ids)")
    p.add_argument("-v", "--verbose", action="store_true", help="log at info level")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = _parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not args.verbose and args.command == "run":
        import distributed  # noqa: F401  (its import configures its loggers: quiet them after)

        for name in list(logging.root.manager.loggerDict):
            if name.split(".")[0] == "distributed":
                logging.getLogger(name).setLevel(logging.WARNING)
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "report":
            from fcdapf_mav.sweep.report import write_report

            doc = write_report(args.dir, args.doc, args.figures)
            print(f"wrote {doc}")
            return 0
        from fcdapf_mav.sweep.generator import generate_scenario

        spec = load_spec(args.spec)
        gen = generate_scenario(spec.generator, spec.sim, spec.seed, args.index)
        print(f"# bound {gen.bound_s:.2f} s; features {gen.features}")
        print(yaml.safe_dump(gen.mapping, sort_keys=False), end="")
        return 0
    except SweepError as exc:
        print(f"fcdapf-sweep: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    from fcdapf_mav.sweep.engine import run_sweep

    spec = load_spec(args.spec)
    for flag, value in (("--workers", args.workers), ("--flush-every", args.flush_every)):
        if value is not None and value < 1:
            print(f"fcdapf-sweep: {flag} = {value}: expected >= 1", file=sys.stderr)
            return 2
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if stop.is_set():  # a second Ctrl-C: give up at once
            raise KeyboardInterrupt
        print("\nfcdapf-sweep: stopping (results so far are kept)", file=sys.stderr)
        stop.set()

    with signals_handled(on_signal):
        out = run_sweep(
            spec,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not args.no_progress,
            stop=stop,
            flush_every=args.flush_every,
            mavlink_logs=args.mavlink_logs,
        )
    print(
        f"{spec.name}: {out.already_done + out.completed}/{out.total} runs on disk "
        f"({out.completed} now, {out.errors} errors, {out.lost} lost) in {out.wall_time_s:.1f} s "
        f"on {out.workers} workers: {out.runs_per_s:.2f} runs/s"
    )
    if out.stopped:
        return 130
    return 1 if out.errors or out.lost else 0


if __name__ == "__main__":
    sys.exit(main())

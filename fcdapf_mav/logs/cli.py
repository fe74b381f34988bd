"""``fcdapf-log``: rebuild CSVs, summary and trajectory plot from any ``.tlog``.

Usage::

    fcdapf-log export RUN_DIR_OR_TLOG [--mission MISSION.yaml] [--out DIR] [--no-plot]

Exit codes: 0 done, 2 bad input (missing file, invalid mission), 1 unexpected failure.

Reading a mission file is the ground station's (its names, slots and map come from the planner):
the console command ``fcdapf-log`` is this module's :func:`main` given the ground station's
mission reader (``fcdapf_mav.gcs.cli.log_main``), so this package imports nothing above it.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence

from fcdapf_mav.logs.context import ExportContext
from fcdapf_mav.logs.export import export_tlog
from fcdapf_mav.logs.tlog import TlogError

MissionContext = Callable[[str], ExportContext]
"""Reads a mission file into what the export may know; raises ``ValueError`` naming the problem."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used by ``fcdapf-gcs export``)."""
    p = argparse.ArgumentParser(
        prog="fcdapf-log",
        description="Rebuild CSVs, summary and trajectory plot from any .tlog (ours, PX4 or "
        "ArduPilot SITL, MAVProxy, QGroundControl).",
    )
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("export", help="rebuild CSV, summary.json and trajectory.png from a .tlog")
    add_export_arguments(e)
    return p


def add_export_arguments(e: argparse.ArgumentParser) -> None:
    """Arguments of the export command."""
    e.add_argument("path", help="run folder (holding mav.tlog) or a .tlog file")
    e.add_argument("--mission", help="mission YAML: vehicle names, slots, map, obstacles")
    e.add_argument("--out", help="output folder (default: the tlog's folder)")
    e.add_argument("--no-plot", action="store_true", help="skip trajectory.png")
    e.add_argument("-v", "--verbose", action="store_true")


def run_export(args: argparse.Namespace, mission_context: MissionContext | None = None) -> int:
    """Execute ``export`` from parsed arguments; returns the exit code."""
    ctx = None
    if args.mission:
        if mission_context is None:
            print(
                "fcdapf-log: --mission needs the ground station's mission reader: run the "
                "console command fcdapf-log (or fcdapf-gcs export)",
                file=sys.stderr,
            )
            return 2
        try:
            ctx = mission_context(args.mission)
        except ValueError as exc:
            print(f"fcdapf-log: invalid mission: {exc}", file=sys.stderr)
            return 2
    try:
        res = export_tlog(args.path, args.out, ctx, plot=not args.no_plot)
    except (TlogError, ValueError) as exc:
        print(f"fcdapf-log: {exc}", file=sys.stderr)
        return 2
    f = res.summary["formation"]
    sep = res.summary["separation"]
    print(
        f"wrote {len(res.csv_paths)} CSV, {res.summary_path}"
        + (f", {res.plot_path}" if res.plot_path else "")
    )
    print(
        json.dumps(
            {
                "first_formed_s": f["first_formed_s"],
                "settled_s": f["settled_s"],
                "held_fraction": f["held_fraction"],
                "min_separation_m": sep["min_m"],
                "vehicles": list(res.summary["vehicles"]),
            }
        )
    )
    return 0


def main(argv: Sequence[str] | None = None, mission_context: MissionContext | None = None) -> int:
    """The export command; ``mission_context`` reads ``--mission`` (without it, ``--mission`` is
    refused with exit 2)."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command == "export":
        return run_export(args, mission_context)
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":
    sys.exit(main())

"""``fcdapf-relay``: a MAVLink-aware UDP fault-injection relay between vehicles and a ground
station.

    fcdapf-relay --link 14540:15540 --link 14541:15541                # transparent
    fcdapf-relay --link 14540:15540 --drop 0.1                        # 10 % loss each way
    fcdapf-relay --link 14540:15540 --plan faults.yaml --seed 3 --events events.jsonl

Point the mission's ``connection: udpin:127.0.0.1:15540`` at the relay; the vehicle keeps sending
to 14540. Runs until Ctrl-C / SIGTERM (or ``--duration``), then prints the counters.

Exit codes: 0 clean stop, 1 runtime failure (port in use, crash), 2 bad arguments, plan or config.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Sequence
from dataclasses import replace
from typing import NoReturn

from fcdapf_mav.cli_common import integer, number, parse_command_line, serve
from fcdapf_mav.relay.config import LINK_FORM, RelayConfig, parse_link
from fcdapf_mav.relay.counters import format_counters
from fcdapf_mav.relay.errors import RelayConfigError, RelayError
from fcdapf_mav.relay.faults import Faults
from fcdapf_mav.relay.plan import FaultPlan, load_plan
from fcdapf_mav.relay.relay import Relay

PROG = "fcdapf-relay"
log = logging.getLogger("fcdapf_mav.relay.cli")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line (no usage dump) and exits 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: error: {message} (see {PROG} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used by the docs)."""
    p = _Parser(
        prog=PROG,
        description="Relay MAVLink over loopback UDP between vehicles and a ground station, "
        "injecting faults: loss, cuts, delay, duplication, reordering, corruption, hostile "
        "datagrams.",
    )
    p.add_argument(
        "--link",
        action="append",
        required=True,
        metavar="[NAME=]VEH:GCS",
        help=f"one per vehicle: {LINK_FORM}; the relay binds VEH (where the vehicle sends) and "
        "forwards to GCS (where the ground station listens)",
    )
    p.add_argument("--plan", help="fault plan, YAML or JSON (docs/relay.md)")
    p.add_argument("--seed", type=integer(), help="random seed (default: the plan's, else 0)")
    p.add_argument("--events", help="write the JSONL event log here")
    p.add_argument(
        "--drop", type=number(0, 1, "a probability"), help="drop probability, every link, each way"
    )
    p.add_argument(
        "--delay-ms", type=number(0, 60000, "ms"), help="extra latency, every link, each way"
    )
    p.add_argument("--jitter-ms", type=number(0, 60000, "ms"), help="± jitter around --delay-ms")
    p.add_argument(
        "--duration", type=number(0, 1e7, "seconds"), help="stop after this many wall seconds"
    )
    p.add_argument("--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return p


def config_from_args(args: argparse.Namespace) -> RelayConfig:
    """The relay config from parsed arguments (``RelayConfigError`` on a bad value)."""
    links = tuple(parse_link(text) for text in args.link)
    plan = load_plan(args.plan) if args.plan else FaultPlan()
    quick = {
        k: v
        for k, v in (
            ("drop", args.drop),
            ("delay_ms", args.delay_ms),
            ("jitter_ms", args.jitter_ms),
        )
        if v is not None
    }
    if quick:
        rule = Faults(**quick)
        links = tuple(
            replace(link, to_gcs=(*link.to_gcs, rule), to_vehicle=(*link.to_vehicle, rule))
            for link in links
        )
    return RelayConfig(links=links, plan=plan, seed=args.seed, events_path=args.events)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the relay; returns the exit code."""
    args = parse_command_line(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        config = config_from_args(args)
    except RelayConfigError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    relay = Relay(config)

    def announce_and_wait(stop: threading.Event) -> None:
        for name in relay.link_names:
            listen = relay.listen_address(name)
            side = relay.gcs_side_address(name)
            gcs = config.links[relay.link_names.index(name)].gcs
            relay_side = f"{side[0]}:{side[1]}" if side else "?:?"
            print(
                f"link {name}: vehicle → {listen[0]}:{listen[1]} → relay {relay_side}"
                f" → gcs {gcs[0]}:{gcs[1]}",
                flush=True,
            )
        stop.wait(args.duration)

    code = serve(PROG, relay, RelayError, log, announce_and_wait)
    if code == 0:
        print(format_counters(relay.counters()), flush=True)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

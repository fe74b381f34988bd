"""``fcdapf-sitl``: run N emulated MAVLink vehicles until Ctrl-C / SIGTERM.

    fcdapf-sitl --vehicles 3                       # PX4: UDP 14540.., like PX4 SITL
    fcdapf-sitl --vehicles 2 --autopilot ardupilot  # TCP 5760, 5770; UDP out 14550, 14560
    fcdapf-sitl --vehicles 3 --speedup 20 --home 47.397742,8.545594,488

Exit codes: 0 clean stop, 1 runtime failure (port in use, crash), 2 bad arguments or config.
At the stop it prints one line of counters per vehicle (frames received, drops, and with signing
the good / unsigned / bad-signature / replayed counts).
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Sequence
from typing import Any

from fcdapf_mav.cli_common import integer, number, parse_command_line, serve
from fcdapf_mav.emulator.config import EmulatorConfig, parse_home
from fcdapf_mav.emulator.emulator import Emulator
from fcdapf_mav.emulator.errors import EmulatorConfigError, EmulatorError
from fcdapf_mav.signing_keys import SigningKeyError, load_key

log = logging.getLogger("fcdapf_mav.emulator.cli")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used by the docs)."""
    p = argparse.ArgumentParser(
        prog="fcdapf-sitl",
        description="Emulate N quadrotors behind PX4- or ArduPilot-like MAVLink 2 links "
        "(loopback only).",
    )
    p.add_argument("--vehicles", type=integer(1), help="number of vehicles (default 1)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), help="flavour (default px4)")
    p.add_argument(
        "--speedup", type=number(0.0, low_open=True), help="vehicle time / wall time (default 1)"
    )
    p.add_argument("--home", help="LAT,LON,ALT of vehicle 0 (deg, deg, m AMSL)")
    p.add_argument(
        "--base-port",
        type=integer(0, 65535, "a port"),
        help="PX4: first UDP port vehicles send to (14540); ArduPilot: first TCP port (5760)",
    )
    p.add_argument("--config", help="YAML or JSON file of EmulatorConfig fields")
    p.add_argument("--gcs", action="store_true", help="PX4: also open the GCS link to 14550")
    key = p.add_mutually_exclusive_group()
    key.add_argument(
        "--signing-key-file",
        metavar="FILE",
        help="sign with the MAVLink 2 key in FILE (64 hex digits, a passphrase, or 32 raw bytes)",
    )
    key.add_argument(
        "--signing-key-env",
        metavar="VAR",
        help="sign with the MAVLink 2 key in environment variable VAR",
    )
    key.add_argument("--signing-key", help=argparse.SUPPRESS)  # refused with the reason
    p.add_argument("--boot-time", type=float, help="seconds until arming is allowed (default 2)")
    p.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return p


def config_from_args(args: argparse.Namespace) -> EmulatorConfig:
    """Config file first, then the flags given on the command line."""
    base = EmulatorConfig.load(args.config) if args.config else EmulatorConfig()
    changes: dict[str, Any] = {}
    if args.vehicles is not None:
        changes["n_vehicles"] = args.vehicles
    if args.autopilot is not None:
        changes["autopilot"] = args.autopilot
    if args.speedup is not None:
        changes["speedup"] = args.speedup
    if args.home is not None:
        changes["home"] = parse_home(args.home)
    if args.base_port is not None:
        changes["base_port"] = args.base_port
    if args.gcs:
        changes["gcs_link"] = True
    if args.signing_key is not None:
        raise SigningKeyError(
            "--signing-key puts the key on the command line, where every user of the machine "
            "can read it (ps); give --signing-key-file FILE or --signing-key-env VAR instead"
        )
    if args.signing_key_file is not None or args.signing_key_env is not None:
        changes["signing_key"], _ = load_key(args.signing_key_file, args.signing_key_env)
    if args.boot_time is not None:
        changes["boot_time_s"] = args.boot_time
    return base.with_changes(**changes) if changes else base


def main(argv: Sequence[str] | None = None) -> int:
    """Run the emulator; returns the exit code."""
    args = parse_command_line(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        config = config_from_args(args)
    except (EmulatorConfigError, ValueError) as exc:
        print(f"fcdapf-sitl: error: {exc}", file=sys.stderr)
        return 2
    emu = Emulator(config)

    def announce_and_wait(stop: threading.Event) -> None:
        for i in range(config.n_vehicles):
            links = ", ".join(f"{name} {conn}" for name, conn in emu.client_endpoints(i))
            print(f"vehicle {i + 1}: {links}", flush=True)
        while not stop.wait(0.5) and emu.running:
            pass

    code = serve("fcdapf-sitl", emu, EmulatorError, log, announce_and_wait)
    for line in counter_lines(emu):
        print(line, flush=True)
    return code


def counter_lines(emu: Emulator) -> list[str]:
    """One line per vehicle: what it received and what it threw away (signing included)."""
    out = []
    for v in emu.stats().vehicles:
        c = v["counters"]
        text = (
            f"vehicle {v['sysid']}: rx {c['rx_frames']} frames, {c['commands']} commands; dropped:"
            f" not for us {c['rx_not_for_us']}, malformed {c['rx_malformed']},"
            f" unhandled {c['rx_unhandled']}"
        )
        sig = v["signing"]
        if sig is not None:
            text += (
                f"; signing: good {sig['good']}, unsigned rejected {sig['unsigned_rejected']},"
                f" unsigned allowed {sig['unsigned_allowed']}, bad signature"
                f" {sig['bad_signature']}, replayed {sig['replayed']}"
            )
        out.append(text)
    return out


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

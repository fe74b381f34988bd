"""``fcdapf-sitl``: run N emulated MAVLink vehicles until Ctrl-C / SIGTERM.

    fcdapf-sitl --vehicles 3                       # PX4: UDP 14540.., like PX4 SITL
    fcdapf-sitl --vehicles 2 --autopilot ardupilot  # TCP 5760, 5770; UDP out 14550, 14560
    fcdapf-sitl --vehicles 3 --speedup 20 --home 47.397742,8.545594,488

Exit codes: 0 clean stop, 1 runtime failure (port in use, crash), 2 bad arguments or config.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from fcdapf_mav.emulator.config import EmulatorConfig, parse_home, parse_key
from fcdapf_mav.emulator.emulator import Emulator
from fcdapf_mav.emulator.errors import EmulatorConfigError, EmulatorError

log = logging.getLogger("fcdapf_mav.emulator.cli")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not >= 1")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is not a port in 0..65535")
    return value


def _speedup(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{value} is not > 0")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used by the docs)."""
    p = argparse.ArgumentParser(
        prog="fcdapf-sitl",
        description="Emulate N quadrotors behind PX4- or ArduPilot-like MAVLink 2 links "
        "(loopback only).",
    )
    p.add_argument("--vehicles", type=_positive_int, help="number of vehicles (default 1)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), help="flavour (default px4)")
    p.add_argument("--speedup", type=_speedup, help="vehicle time / wall time (default 1)")
    p.add_argument("--home", help="LAT,LON,ALT of vehicle 0 (deg, deg, m AMSL)")
    p.add_argument(
        "--base-port",
        type=_port,
        help="PX4: first UDP port vehicles send to (14540); ArduPilot: first TCP port (5760)",
    )
    p.add_argument("--config", help="YAML or JSON file of EmulatorConfig fields")
    p.add_argument("--gcs", action="store_true", help="PX4: also open the GCS link to 14550")
    p.add_argument("--signing-key", help="MAVLink 2 signing key, 64 hex digits")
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
        changes["signing_key"] = parse_key(args.signing_key)
    if args.boot_time is not None:
        changes["boot_time_s"] = args.boot_time
    return base.with_changes(**changes) if changes else base


def main(argv: Sequence[str] | None = None) -> int:
    """Run the emulator; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse printed the message
        return int(exc.code) if isinstance(exc.code, int) else 2
    logging.basicConfig(
        level=getattr(logging, args.log_level), format="%(asctime)s %(levelname)s %(message)s"
    )
    try:
        config = config_from_args(args)
    except (EmulatorConfigError, ValueError) as exc:
        print(f"fcdapf-sitl: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        log.info("signal %d: stopping", signum)
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    emu = Emulator(config)
    code = 0
    try:
        emu.start()
        for i in range(config.n_vehicles):
            links = ", ".join(f"{name} {conn}" for name, conn in emu.client_endpoints(i))
            print(f"vehicle {i + 1}: {links}", flush=True)
        while not stop.wait(0.5) and emu.running:
            pass
    except EmulatorError as exc:
        print(f"fcdapf-sitl: error: {exc}", file=sys.stderr)
        code = 1
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    try:
        emu.stop()
    except EmulatorError as exc:
        print(f"fcdapf-sitl: error: {exc}", file=sys.stderr)
        code = 1
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

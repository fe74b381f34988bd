"""Start real PX4 or ArduPilot SITL vehicles where a mission expects them; stop them again.

    python sitl/launch.py px4 [N] [options]        (sitl/px4_sih.sh runs this)
    python sitl/launch.py ardupilot [N] [options]  (sitl/ardupilot_copter.sh runs this)

Instance i plays the mission vehicle with system id i+1: it boots at that vehicle's start
(converted from the map frame with the mission's ``home``) and its MAVLink arrives on the UDP
port the mission listens on (PX4 14540+i, ArduPilot 14550+10i). N defaults to the number of
vehicles in the mission. The command returns to the shell only when stopped: Ctrl-C (or
SIGTERM) stops every process it started. ``--detach`` returns once all are up and leaves
them running until ``--stop`` (same ``--state``). See sitl/README.md.

Exit status: 0 started and stopped cleanly (or ``--detach``: up), 1 a vehicle failed to come up
or died, 2 bad input (checkout, binary, mission, busy port), 130 interrupted while starting.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import signal
import sys
import uuid
from pathlib import Path

import ardupilot_cmd
import px4_build
import run_control
from instance_plan import LaunchError, LaunchPlan, check_speedup
from start_positions import StartError, check_mission_file, mission_starts
from supervisor import Interrupted, Supervisor

log = logging.getLogger("sitl")
ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MISSIONS = {
    "px4": ROOT / "missions" / "v_formation_px4_sitl.yaml",
    "ardupilot": ROOT / "missions" / "v_formation_ardupilot_sitl.yaml",
}
SCRIPTS = {"px4": "sitl/px4_sih.sh", "ardupilot": "sitl/ardupilot_copter.sh"}


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        prog=os.environ.get("FCDAPF_SITL_SCRIPT", "launch.py"),
        description="Start real SITL vehicles for a mission (see sitl/README.md).",
    )
    ap.add_argument("autopilot", choices=("px4", "ardupilot"))
    ap.add_argument("n", nargs="?", type=int, help="instances (default: the mission's vehicles)")
    ap.add_argument(
        "--mission",
        default=os.environ.get("MISSION"),
        help="mission YAML (default: the shipped *_sitl mission; env MISSION)",
    )
    ap.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        help="simulation speed-up (PX4 speed factor / ArduPilot --speedup)",
    )
    ap.add_argument(
        "--state", help="run state dir (default ${TMPDIR:-/tmp}/fcdapf-sitl-<ap>-<uid>)"
    )
    ap.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        help="wall seconds to wait for every HEARTBEAT (default 60)",
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--detach", action="store_true", help="return once up; stop with --stop")
    mode.add_argument("--stop", action="store_true", help="stop a --detach'ed start")
    px4 = ap.add_argument_group("PX4 (env PX4_DIR, PX4_BOARD, PX4_BUILD_DIR)")
    px4.add_argument(
        "--board",
        default=os.environ.get("PX4_BOARD"),
        help="build/<board> of PX4_DIR to run when there are several",
    )
    px4.add_argument(
        "--build-dir",
        default=os.environ.get("PX4_BUILD_DIR"),
        help="a PX4 SITL build folder (bin/px4, etc/) instead of PX4_DIR",
    )
    ardu = ap.add_argument_group("ArduPilot (env ARDUPILOT_DIR, ARDUPILOT_BIN)")
    ardu.add_argument(
        "--sim-vehicle",
        action="store_true",
        help="start through Tools/autotest/sim_vehicle.py and MAVProxy",
    )
    ardu.add_argument(
        "--sim-vehicle-args", default="", help="extra sim_vehicle.py arguments (one string)"
    )
    ardu.add_argument(
        "--binary",
        default=os.environ.get("ARDUPILOT_BIN"),
        help="arducopter SITL binary (default ARDUPILOT_DIR/build/sitl/bin/arducopter)",
    )
    ardu.add_argument("--defaults", help="copter parameter defaults file")
    ns = ap.parse_args(argv)
    ns.script = os.environ.get("FCDAPF_SITL_SCRIPT", SCRIPTS[ns.autopilot])
    return ns


def state_dir(ns: argparse.Namespace) -> Path:
    if ns.state:
        return Path(ns.state).expanduser().absolute()
    return Path(os.environ.get("TMPDIR", "/tmp")) / f"fcdapf-sitl-{ns.autopilot}-{os.getuid()}"


def build_plan(ns: argparse.Namespace, state: Path) -> tuple[LaunchPlan, Path]:
    """The mission's starts and the autopilot's recipe; raises LaunchError/StartError."""
    mission = Path(ns.mission).expanduser() if ns.mission else DEFAULT_MISSIONS[ns.autopilot]
    ardupilot_dir = os.environ.get("ARDUPILOT_DIR")
    # the checkout first (cheap), then the mission (loads the planner)
    check_speedup(ns.speedup)
    check_mission_file(mission)
    if ns.autopilot == "px4":
        build = px4_build.locate_build(os.environ.get("PX4_DIR"), ns.board, ns.build_dir)
    elif ns.sim_vehicle:
        runner = ardupilot_cmd.locate_sim_vehicle(ardupilot_dir, ns.speedup)
    else:
        binary = ardupilot_cmd.locate_binary(ardupilot_dir, ns.binary)
        defaults = ardupilot_cmd.locate_defaults(ardupilot_dir, binary, ns.defaults)
    if ns.n is not None and ns.n < 1:
        raise LaunchError(f"N = {ns.n}: expected at least 1 instance")
    starts = mission_starts(mission, ns.n)
    if ns.autopilot == "px4":
        bc = shutil.which("bc") is not None
        return px4_build.plan_px4(build, starts, ns.speedup, state, bc), mission
    if ns.sim_vehicle:
        plan = ardupilot_cmd.plan_sim_vehicle(
            runner, starts, ns.speedup, state, ns.sim_vehicle_args
        )
        return plan, mission
    return ardupilot_cmd.plan_raw(binary, defaults, starts, ns.speedup, state), mission


def report_ready(sup: Supervisor, ns: argparse.Namespace, mission: Path, state: Path) -> None:
    up_s = max(r.first_heartbeat_wall_s or 0.0 for r in sup.running) - sup.started_wall_s
    log.info(
        "ready: %d %s SITL instance(s) up in %.1f s, speed-up %g; state in %s",
        len(sup.running),
        ns.autopilot,
        up_s,
        ns.speedup,
        state,
    )
    for r in sup.running:
        s = r.plan.start
        log.info(
            "  %-8s sysid %d  udpin:127.0.0.1:%d  start N%g E%g (%.7f, %.7f)",
            s.name,
            s.sysid,
            r.plan.mission_port,
            s.north_m,
            s.east_m,
            s.lat_deg,
            s.lon_deg,
        )
    log.info("fly with: fcdapf-gcs --mission %s", mission)
    log.info("stop with: Ctrl-C, or %s --stop --state %s", ns.script, state)


def run(ns: argparse.Namespace) -> int:
    state = state_dir(ns)
    if ns.stop:
        return run_control.stop(state)
    busy = run_control.running_launcher(state)
    if busy is not None:
        raise LaunchError(
            f"vehicles are already running from {state} (launcher pid {busy}); stop them "
            f"first: {ns.script} --stop --state {state}"
        )
    state.mkdir(mode=0o700, parents=True, exist_ok=True)
    if ns.detach:
        return run_control.detach(sys.argv, state)
    stop_reason: list[str] = []

    def on_signal(signum: int, _frame: object) -> None:
        stop_reason.append(signal.Signals(signum).name)

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    plan, mission = build_plan(ns, state)
    for note in plan.notes:
        log.warning("note: %s", note)
    sup = Supervisor(
        plan, state, ns.timeout, uuid.uuid4().hex, lambda: stop_reason[0] if stop_reason else None
    )
    sup.check_free()
    try:
        sup.start()
    except Interrupted as exc:
        log.error("%s: stopped the instances started so far", exc)
        return 130
    except LaunchError as exc:
        log.error("%s", exc)
        return 1
    report_ready(sup, ns, mission, state)
    sup.mark_ready()
    return sup.supervise()


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stdout)
    ns = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return run(ns)
    except (LaunchError, StartError) as exc:
        print(f"{ns.script}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""ArduPilot Copter SITL: plan one vehicle per instance, raw ``arducopter`` or ``sim_vehicle.py``.

Both deliver instance i's MAVLink (system id i+1, home = the mission start of that vehicle) to
UDP 127.0.0.1:14550+10i, where the mission listens (``udpin:127.0.0.1:14550+10i``):

* **raw** (default, no MAVProxy): ``build/sitl/bin/arducopter`` (or ``--binary`` /
  ``ARDUPILOT_BIN``) with ``--serial0 udpclient:127.0.0.1:<port>``: SERIAL0, ArduPilot's first
  MAVLink port, becomes a UDP client that sends to the mission's port (instead of the default
  TCP server on 5760+10i that waits for a client). ``--sysid``, ``--home lat,lon,alt,0``,
  ``--defaults`` with the copter parameters (``Tools/autotest/default_params/copter.parm`` of
  the checkout, or ``default_params/copter.parm`` beside a prebuilt binary), ``--speedup``,
  ``-I i`` (ArduPilot adds 10i to its own ports), ``-w`` (fresh eeprom every start).
* **sim_vehicle** (``--sim-vehicle``): ``Tools/autotest/sim_vehicle.py -v ArduCopter -I i``,
  which starts the binary (SERIAL0 on TCP 5760+10i) and MAVProxy between it and us;
  ``--no-extra-ports --out 127.0.0.1:<port>`` makes MAVProxy deliver to exactly the mission's
  port (its default outputs differ between ArduPilot versions), ``--mavproxy-args
  --non-interactive`` keeps MAVProxy running without a terminal (it quits at the end of its
  standard input otherwise), ``--no-rebuild`` never builds, ``--sysid``,
  ``--custom-location``, ``--speedup`` (whole numbers only there) and ``-w`` as above. Extra
  sim_vehicle.py arguments go in ``--sim-vehicle-args``.
"""

from __future__ import annotations

import os
import shlex
from pathlib import Path

from instance_plan import InstancePlan, LaunchError, LaunchPlan, check_mission_link, check_speedup
from port_check import PortNeed
from start_positions import Start

MAVLINK_UDP_BASE = 14550
PORT_STEP = 10
"""ArduPilot's ``-I i`` moves every port of the instance by 10 i."""
SERIAL0_TCP_BASE = 5760
SERIAL1_TCP_BASE = 5762
SERIAL2_TCP_BASE = 5763
RC_IN_UDP_BASE = 5501
COPTER_MODEL = "+"
"""sim_vehicle.py's default ArduCopter frame ``quad`` is this model."""


def mission_port(i: int) -> int:
    return MAVLINK_UDP_BASE + PORT_STEP * i


def _home(s: Start) -> str:
    return f"{s.lat_deg:.7f},{s.lon_deg:.7f},{s.alt_m:g},0"


def locate_binary(ardupilot_dir: str | None, binary: str | None) -> Path:
    """``--binary`` / ARDUPILOT_BIN, else ARDUPILOT_DIR/build/sitl/bin/arducopter."""
    if binary:
        path = Path(binary).expanduser()
        what = "--binary / ARDUPILOT_BIN"
    elif ardupilot_dir:
        root = Path(ardupilot_dir).expanduser()
        if not root.is_dir():
            raise LaunchError(
                f"ARDUPILOT_DIR={ardupilot_dir}: no such directory (expected an ardupilot checkout)"
            )
        path = root / "build" / "sitl" / "bin" / "arducopter"
        what = "ARDUPILOT_DIR"
    else:
        raise LaunchError(
            "set ARDUPILOT_DIR to your ardupilot checkout (built with `./waf configure --board "
            "sitl && ./waf copter`), or ARDUPILOT_BIN (--binary) to an arducopter SITL binary"
        )
    if not path.is_file():
        raise LaunchError(
            f"{what}: no {path}: build it in the checkout with `./waf configure --board sitl && "
            "./waf copter`"
        )
    if not os.access(path, os.X_OK):
        raise LaunchError(f"{what}: {path} is not executable")
    return path


def locate_defaults(ardupilot_dir: str | None, binary: Path, defaults: str | None) -> Path:
    """The copter parameter defaults: ``--defaults``, the checkout's, or beside the binary."""
    if defaults:
        candidates = [Path(defaults).expanduser()]
    else:
        candidates = []
        if ardupilot_dir:
            candidates.append(
                Path(ardupilot_dir).expanduser() / "Tools/autotest/default_params/copter.parm"
            )
        candidates.append(binary.parent / "default_params" / "copter.parm")
    for c in candidates:
        if c.is_file():
            if "," in str(c):
                raise LaunchError(f"{c}: arducopter --defaults takes a comma-separated list")
            return c
    raise LaunchError(
        "no copter parameter defaults: looked for " + ", ".join(str(c) for c in candidates)
    )


def plan_raw(
    binary: Path, defaults: Path, starts: list[Start], speedup: float, state: Path
) -> LaunchPlan:
    """One ``arducopter`` per start; SERIAL0 a UDP client sending to the mission's port."""
    check_speedup(speedup)
    plans = []
    for s in starts:
        i = s.index
        port = mission_port(i)
        label = f"ArduPilot instance {i}"
        check_mission_link(s, port, label)
        argv = (
            str(binary),
            "--model", COPTER_MODEL,
            "--speedup", f"{speedup:g}",
            "-I", str(i),
            "--sysid", str(s.sysid),
            "--home", _home(s),
            "--defaults", str(defaults),
            "--serial0", f"udpclient:127.0.0.1:{port}",
            "-w",
        )  # fmt: skip
        plans.append(_instance(label, s, argv, state, port, _binary_ports(i, label)))
    return LaunchPlan("ardupilot", tuple(plans))


def locate_sim_vehicle(ardupilot_dir: str | None, speedup: float) -> tuple[str, ...]:
    """How to run the checkout's sim_vehicle.py (checked with the binary it will start)."""
    check_speedup(speedup)
    if speedup != int(speedup):
        raise LaunchError(f"--speedup {speedup:g}: sim_vehicle.py takes a whole number")
    if not ardupilot_dir:
        raise LaunchError("--sim-vehicle needs ARDUPILOT_DIR (the checkout with Tools/autotest)")
    script = Path(ardupilot_dir).expanduser() / "Tools" / "autotest" / "sim_vehicle.py"
    if not script.is_file():
        raise LaunchError(f"ARDUPILOT_DIR: no {script} (expected an ardupilot checkout)")
    locate_binary(ardupilot_dir, None)  # sim_vehicle.py --no-rebuild runs that one
    return (str(script),) if os.access(script, os.X_OK) else ("python3", str(script))


def plan_sim_vehicle(
    runner: tuple[str, ...], starts: list[Start], speedup: float, state: Path, extra_args: str
) -> LaunchPlan:
    """One ``sim_vehicle.py`` (binary + MAVProxy) per start, instance 0 first."""
    extra = tuple(shlex.split(extra_args))
    plans = []
    for s in starts:
        i = s.index
        port = mission_port(i)
        label = f"ArduPilot instance {i} (sim_vehicle.py)"
        check_mission_link(s, port, label)
        argv = (
            *runner,
            "-v", "ArduCopter",
            "-I", str(i),
            "--sysid", str(s.sysid),
            f"--custom-location={_home(s)}",
            "--speedup", str(int(speedup)),
            "-w",
            "--no-rebuild",
            "--no-extra-ports",
            "--out", f"127.0.0.1:{port}",
            "--mavproxy-args=--non-interactive",
            *extra,
        )  # fmt: skip
        master = PortNeed(
            "tcp", SERIAL0_TCP_BASE + PORT_STEP * i, f"{label} SERIAL0 (MAVProxy's master)"
        )
        ports = (master, *_binary_ports(i, label))
        plans.append(_instance(label, s, argv, state, port, ports))
    return LaunchPlan("ardupilot", tuple(plans), one_by_one=True)


def _binary_ports(i: int, label: str) -> tuple[PortNeed, ...]:
    """The ports the arducopter binary of instance ``i`` opens besides its SERIAL0 (which the
    plan names: a UDP client, or MAVProxy's TCP master): checked free before it starts."""
    step = PORT_STEP * i
    return (
        PortNeed("tcp", SERIAL1_TCP_BASE + step, f"{label} SERIAL1"),
        PortNeed("tcp", SERIAL2_TCP_BASE + step, f"{label} SERIAL2"),
        PortNeed("udp", RC_IN_UDP_BASE + step, f"{label} RC input"),
    )


def _instance(
    label: str, s: Start, argv: tuple[str, ...], state: Path, port: int, ports: tuple[PortNeed, ...]
) -> InstancePlan:
    work = state / str(s.index)
    return InstancePlan(
        label=label,
        start=s,
        argv=argv,
        env={},
        workdir=work,
        log_path=work / "console.log",
        mission_port=port,
        ports=ports,
    )

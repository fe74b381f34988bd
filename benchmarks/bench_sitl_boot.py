"""Real-SITL boot benchmark (run by hand): first HEARTBEAT, armable, achieved speed-up.

    .venv/bin/python benchmarks/bench_sitl_boot.py --sitl-dir ../shared/sitl [--quick] [--json F]

Boots real PX4 SITL (SIH) and ArduPilot Copter SITL (raw arducopter) with the project's own
launchers (``sitl/px4_sih.sh``, ``sitl/ardupilot_copter.sh --detach``) from a stand-in checkout
of symlinks to the prebuilt binaries in ``--sitl-dir`` (``sitl/checkout_from_prebuilt.py``),
the shipped ``*_sitl`` missions as they stand, 1 and 3 instances, at each speed-up, and measures
per instance, over MAVLink on the mission's own ports:

* **boot to first HEARTBEAT**: process start to the launcher hearing the instance's HEARTBEAT on
  the mission port (``run.json``: ``spawn_wall_s``, ``first_heartbeat_wall_s``), and launcher
  start to "ready" (all instances up);
* **boot to armable**: process start to an ACCEPTED arm (MAV_CMD_COMPONENT_ARM_DISARM), retried
  every 0.5 s of vehicle time from the first message heard; ArduPilot first gets GUIDED (custom
  mode 4, retried the same way) and ``REQUEST_DATA_STREAM`` (it streams nothing unasked).
  Disarmed again at once. Reported in wall seconds and in vehicle seconds
  (``ATTITUDE.time_boot_ms``), with the number of arm tries: 1 try means the vehicle was
  already armable when first heard (an upper bound);
* **achieved speed-up**: vehicle/wall ratio of ``ATTITUDE.time_boot_ms`` over ``WINDOW_S`` wall
  seconds after every instance is armable.

Holds ``/tmp/fcdapf-real-sitl.lock`` while any simulator runs; every simulator runs under the
prebuilt folder's ``shim/bind_loopback.so`` (loopback only). Prints Markdown (for
sitl/README.md and docs/real-vehicles.md); ``--json`` keeps the raw numbers. Machine load
matters a lot (the simulators are CPU-bound at speed-up 10): the load average is printed.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import platform
import selectors
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

ROOT = Path(__file__).resolve().parents[1]
SITL = ROOT / "sitl"
sys.path.insert(0, str(SITL))
from heartbeat_wait import frames_with_ids  # noqa: E402 - the launchers' own frame filter

LOCK_PATH = Path("/tmp/fcdapf-real-sitl.lock")
WINDOW_S = 5.0
"""Wall seconds over which the vehicle/wall ratio is measured."""
ARM_RETRY_VEHICLE_S = 0.5
BIND_WAIT_S = 60.0
ARMABLE_TIMEOUT_VEHICLE_S = 120.0
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_RESULT_ACCEPTED = 0
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
ARDUCOPTER_GUIDED = 4
MAV_DATA_STREAM_ALL = 0
PORTS = {"px4": lambda i: 14540 + i, "ardupilot": lambda i: 14550 + 10 * i}
FULL = [("px4", 1, 1.0), ("px4", 3, 1.0), ("px4", 1, 10.0), ("px4", 3, 10.0),
        ("px4", 1, 11.5), ("ardupilot", 1, 1.0), ("ardupilot", 3, 1.0),
        ("ardupilot", 1, 10.0), ("ardupilot", 3, 10.0)]  # fmt: skip
QUICK = [("px4", 3, 10.0), ("ardupilot", 3, 10.0), ("ardupilot", 1, 1.0)]


WANTED_IDS = frozenset({0, 30, 77})
"""HEARTBEAT, ATTITUDE, COMMAND_ACK: the only messages parsed (PX4 at 10x sends thousands a
second; parsing them all in Python would take a core from the simulators being measured)."""


class Link:
    """A UDP port on 127.0.0.1 as a mission's ``udpin`` sees it; replies go to each sysid's
    own sender address."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        deadline = time.monotonic() + BIND_WAIT_S
        while True:  # other work on the machine (emulator tests) may hold the port briefly
            try:
                self.sock.bind(("127.0.0.1", port))
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        self.sock.setblocking(False)
        self.parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser.robust_parsing = True
        self.addr: dict[int, Any] = {}

    def read(self, limit: int = 500) -> list[Any]:
        msgs = []
        for _ in range(limit):
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            for frame in frames_with_ids(data, WANTED_IDS):
                for m in self.parser.parse_buffer(frame) or []:
                    if m.get_type() != "BAD_DATA":
                        self.addr[m.get_srcSystem()] = addr
                        msgs.append(m)
        return msgs

    def send(self, sysid: int, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.parser), self.addr[sysid])

    def close(self) -> None:
        self.sock.close()


@dataclass
class Probe:
    """One instance as heard on a connection, and what happened to it."""

    index: int
    sysid: int
    autopilot: str
    speedup: float
    link: Link
    heard: bool = False
    boot_ms: int | None = None
    guided: bool = False
    arm_attempts: int = 0
    armed_wall_s: float | None = None
    armed_vehicle_s: float | None = None
    next_try_wall_s: float = 0.0
    ratio_samples: list[tuple[float, int]] = field(default_factory=list)

    def handle(self, msg: Any, now: float) -> None:
        self.heard = True
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self.boot_ms = msg.time_boot_ms
            self.ratio_samples.append((now, msg.time_boot_ms))
        elif kind == "HEARTBEAT" and self.autopilot == "ardupilot":
            self.guided = self.guided or msg.custom_mode == ARDUCOPTER_GUIDED
        elif kind == "COMMAND_ACK" and msg.result == MAV_RESULT_ACCEPTED:
            if msg.command == MAV_CMD_COMPONENT_ARM_DISARM and self.armed_wall_s is None:
                self.armed_wall_s = now
                self.armed_vehicle_s = None if self.boot_ms is None else self.boot_ms / 1000
                self._command(MAV_CMD_COMPONENT_ARM_DISARM, 0.0)  # disarm again
            elif msg.command == MAV_CMD_DO_SET_MODE:
                self.guided = True

    def _command(self, command: int, p1: float, p2: float = 0.0) -> None:
        msg = self.link.parser.command_long_encode(self.sysid, 1, command, 0, p1, p2, 0, 0, 0, 0, 0)
        self.link.send(self.sysid, msg)

    def tick(self, now: float) -> None:
        """Ask again (streams, GUIDED, arm) every ARM_RETRY_VEHICLE_S of vehicle time."""
        if not self.heard or self.armed_wall_s is not None or now < self.next_try_wall_s:
            return
        self.next_try_wall_s = now + ARM_RETRY_VEHICLE_S / self.speedup
        if self.autopilot == "ardupilot":
            ask = self.link.parser.request_data_stream_encode(
                self.sysid, 1, MAV_DATA_STREAM_ALL, 10, 1
            )
            self.link.send(self.sysid, ask)
            if not self.guided:
                self._command(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                              ARDUCOPTER_GUIDED)  # fmt: skip
                return
        self.arm_attempts += 1
        self._command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)


def pump(probes: list[Probe], until: Any, timeout_s: float) -> None:
    """Read every link until ``until()`` or ``timeout_s`` wall seconds have passed."""
    by_link: dict[int, tuple[Link, dict[int, Probe]]] = {}
    for p in probes:
        by_link.setdefault(id(p.link), (p.link, {}))[1][p.sysid] = p
    sel = selectors.DefaultSelector()
    for link, members in by_link.values():
        sel.register(link.sock, selectors.EVENT_READ, (link, members))
    deadline = time.monotonic() + timeout_s
    try:
        while not until() and time.monotonic() < deadline:
            for key, _ in sel.select(0.02):
                link, members = key.data
                for msg in link.read():
                    if (p := members.get(msg.get_srcSystem())) is not None:
                        p.handle(msg, time.time())
            now = time.time()
            for p in probes:
                p.tick(now)
    finally:
        sel.close()


def ratio(samples: list[tuple[float, int]], since_wall_s: float) -> float | None:
    window = [s for s in samples if s[0] >= since_wall_s]
    if len(window) < 2 or window[-1][0] - window[0][0] < 1.0:
        return None
    (w0, b0), (w1, b1) = window[0], window[-1]
    return (b1 - b0) / 1000.0 / (w1 - w0)


def run_case(
    autopilot: str, n: int, speedup: float, checkouts: Path, shim: Path, tmp: Path
) -> dict:
    """Boot, probe, stop one set. PX4 is probed from the start on its GCS link (every instance
    sends it to 14550), so arming is tried from its first HEARTBEAT while the launcher still
    holds the mission ports; ArduPilot (armable only after ~42 s vehicle) on the mission ports
    once the launcher is ready."""
    state = tmp / f"state-{autopilot}-{n}-{speedup:g}"
    env = {**os.environ, "PYTHON": sys.executable, "LD_PRELOAD": str(shim)}
    env["PX4_DIR" if autopilot == "px4" else "ARDUPILOT_DIR"] = str(
        checkouts / ("PX4-Autopilot" if autopilot == "px4" else "ardupilot")
    )
    script = SITL / ("px4_sih.sh" if autopilot == "px4" else "ardupilot_copter.sh")
    load = os.getloadavg()[0]
    probes: list[Probe] = []
    if autopilot == "px4":
        gcs = Link(14550)
        probes = [Probe(i, i + 1, autopilot, speedup, gcs) for i in range(n)]
    t0 = time.time()
    launcher = subprocess.Popen(["bash", str(script), str(n), "--speedup", f"{speedup:g}",
                                 "--state", str(state), "--detach", "--timeout", "180"],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)  # fmt: skip
    try:
        pump(probes, lambda: launcher.poll() is not None, 240.0)
        ready_s = time.time() - t0
        said = launcher.communicate()[0]
        if launcher.returncode != 0:
            raise RuntimeError(f"{script.name} failed:\n{said}")
        run = json.loads((state / "run.json").read_text())
        if autopilot == "ardupilot":
            probes = [Probe(i["index"], i["sysid"], autopilot, speedup, Link(i["port"]))
                      for i in run["instances"]]  # fmt: skip
        pump(probes, lambda: all(p.armed_wall_s is not None for p in probes),
             ARMABLE_TIMEOUT_VEHICLE_S / min(speedup, 1.0) + 30.0)  # fmt: skip
        since = time.time()
        pump(probes, lambda: False, WINDOW_S)
        rows = []
        for p, inst in zip(probes, run["instances"], strict=True):
            spawn = inst["spawn_wall_s"]
            rows.append({
                "index": p.index,
                "first_heartbeat_s": inst["first_heartbeat_wall_s"] - spawn,
                "armable_wall_s": None if p.armed_wall_s is None else p.armed_wall_s - spawn,
                "armable_vehicle_s": p.armed_vehicle_s,
                "arm_attempts": p.arm_attempts,
                "ratio": ratio(p.ratio_samples, since),
            })  # fmt: skip
    finally:
        for link in {id(p.link): p.link for p in probes}.values():
            link.close()
        if launcher.poll() is None:
            launcher.kill()
        subprocess.run(["bash", str(script), "--stop", "--state", str(state)], env=env,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    return {"autopilot": autopilot, "n": n, "speedup": speedup, "launcher_ready_s": ready_s,
            "load_1min": load, "instances": rows}  # fmt: skip


def span(values: list[float | None], fmt: str = "{:.1f}") -> str:
    vals = [v for v in values if v is not None]
    if not vals:
        return "–"
    lo, hi = min(vals), max(vals)
    return (
        fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}–{fmt.format(hi)}"
    )


def markdown(results: list[dict]) -> str:
    lines = [
        "| autopilot | N | speed-up asked | launcher ready (s wall) "
        "| boot→first HEARTBEAT (s wall) | boot→armable (s wall) | armable at (s vehicle) "
        "| arm tries | achieved vehicle/wall | load (1 min) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        inst = r["instances"]
        lines.append(
            f"| {r['autopilot']} | {r['n']} | {r['speedup']:g} | {r['launcher_ready_s']:.1f} "
            f"| {span([i['first_heartbeat_s'] for i in inst])} "
            f"| {span([i['armable_wall_s'] for i in inst])} "
            f"| {span([i['armable_vehicle_s'] for i in inst])} "
            f"| {span([i['arm_attempts'] for i in inst], '{:d}')} "
            f"| {span([i['ratio'] for i in inst], '{:.2f}')} | {r['load_1min']:.1f} |"
        )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sitl-dir", type=Path, default=Path(os.environ.get("FCDAPF_SITL_DIR", "")))
    ap.add_argument("--quick", action="store_true", help="3 cases instead of 9")
    ap.add_argument("--case", action="append", default=[], metavar="AUTOPILOT,N,SPEEDUP",
                    help="run only these cases, e.g. --case px4,3,10 (repeatable)")  # fmt: skip
    ap.add_argument("--json", type=Path, help="write the raw numbers here")
    ns = ap.parse_args()
    prebuilt = ns.sitl_dir.expanduser().resolve()
    shim = prebuilt / "shim" / "bind_loopback.so"
    if not shim.is_file():
        print(f"--sitl-dir {prebuilt}: no shim/bind_loopback.so (the reference SITL folder)")
        return 2
    print(f"# machine: {platform.processor() or platform.machine()}, nproc {os.cpu_count()}, "
          f"Python {platform.python_version()}", flush=True)  # fmt: skip
    results = []
    with tempfile.TemporaryDirectory(prefix="bench-sitl-") as tmp, LOCK_PATH.open("a") as lock:
        subprocess.run([sys.executable, str(SITL / "checkout_from_prebuilt.py"), str(prebuilt),
                        tmp], check=True, capture_output=True)  # fmt: skip
        fcntl.flock(lock, fcntl.LOCK_EX)
        cases = [(a, int(n), float(s)) for a, n, s in (c.split(",") for c in ns.case)]
        for autopilot, n, speedup in cases or (QUICK if ns.quick else FULL):
            r = run_case(autopilot, n, speedup, Path(tmp), shim, Path(tmp))
            results.append(r)
            print(json.dumps(r), flush=True)
    print(markdown(results))
    if ns.json:
        ns.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Fixtures for the tests of the project's SITL launch scripts (``sitl/``).

The scripts are run exactly as a user runs them (``sitl/px4_sih.sh``, ``sitl/ardupilot_copter.sh``)
in subprocesses. Tests marked ``sitl`` run them against the real reference binaries: the folder
named by ``FCDAPF_SITL_DIR`` (``.ci/run`` sets it to ``../shared/sitl``), wrapped in a stand-in
checkout of symlinks (``sitl/checkout_from_prebuilt.py``) and run under that folder's
``shim/bind_loopback.so`` so every socket stays on loopback. Without ``FCDAPF_SITL_DIR`` they are
skipped with the reason.

Everything that binds the fixed SITL ports holds the machine-wide lock
``/tmp/fcdapf-real-sitl.lock`` (team rule) for as long as it runs: ``sitl_lock``.
"""

from __future__ import annotations

import fcntl
import json
import os
import selectors
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SITL = ROOT / "sitl"
LOCK_PATH = Path("/tmp/fcdapf-real-sitl.lock")
LOCK_WAIT_S = 240.0
SITL_DIR_ENV = "FCDAPF_SITL_DIR"
SKIP_REASON = (
    "real SITL not available: set FCDAPF_SITL_DIR to the reference SITL folder "
    "(px4/bin/px4, ardupilot/arducopter; .ci/run sets it to ../shared/sitl)"
)
RUN_ENV = "FCDAPF_SITL_RUN"
SCRIPTS = {"px4": SITL / "px4_sih.sh", "ardupilot": SITL / "ardupilot_copter.sh"}
BASH = shutil.which("bash") or "/bin/bash"
"""Absolute, so that a test may hand the scripts a PATH of its own."""


def prebuilt_dir() -> tuple[Path | None, str]:
    """The reference SITL folder from FCDAPF_SITL_DIR, or None and why not."""
    raw = os.environ.get(SITL_DIR_ENV, "")
    if not raw:
        return None, SKIP_REASON
    path = Path(raw).expanduser().resolve()
    need = ["px4/bin/px4", "px4/etc/init.d-posix/rcS", "ardupilot/arducopter",
            "ardupilot/default_params/copter.parm", "shim/bind_loopback.so"]  # fmt: skip
    missing = [n for n in need if not (path / n).exists()]
    if missing:
        return None, f"{SKIP_REASON}; {SITL_DIR_ENV}={raw} lacks {', '.join(missing)}"
    return path, ""


@pytest.fixture(scope="session")
def prebuilt() -> Path:
    path, reason = prebuilt_dir()
    if path is None:
        pytest.skip(reason)
    return path


@pytest.fixture
def sitl_lock() -> Iterator[None]:
    """Hold the machine-wide real-SITL lock (fixed ports) for the test."""
    with LOCK_PATH.open("a") as fh:
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    pytest.fail(f"{LOCK_PATH} still held by another run after {LOCK_WAIT_S:g} s")
                time.sleep(0.5)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@pytest.fixture
def checkouts(prebuilt: Path, tmp_path: Path) -> dict[str, Path]:
    """Stand-in PX4-Autopilot and ardupilot checkouts of symlinks to the reference binaries."""
    out = subprocess.run(
        [sys.executable, str(SITL / "checkout_from_prebuilt.py"), str(prebuilt), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 0, out.stderr
    return {"px4": tmp_path / "PX4-Autopilot", "ardupilot": tmp_path / "ardupilot"}


def script_env(**extra: str) -> dict[str, str]:
    """The user's environment minus any checkout variables, plus ``extra``."""
    env = {k: v for k, v in os.environ.items()
           if k not in {"PX4_DIR", "PX4_BOARD", "PX4_BUILD_DIR", "ARDUPILOT_DIR", "ARDUPILOT_BIN",
                        "MISSION", "LD_PRELOAD"}}  # fmt: skip
    return {**env, "PYTHON": sys.executable, **extra}


def run_script(autopilot: str, args: list[str], env: dict[str, str], timeout_s: float = 60.0):
    """Run a launch script to completion (errors, ``--detach``, ``--stop``)."""
    return subprocess.run(
        [BASH, str(SCRIPTS[autopilot]), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


@dataclass
class Foreground:
    """A launch script running in the foreground, as in a terminal (output read unbuffered)."""

    proc: subprocess.Popen[bytes]
    output: list[str]
    pending: bytes = b""

    def _read(self, until_line: str | None, timeout_s: float) -> bool:
        """Collect output lines until one starts with ``until_line`` (True) or EOF/timeout.

        Lines after that one stay in ``pending`` for the next call.
        """
        assert self.proc.stdout is not None
        if self._take_lines(until_line):
            return True
        fd = self.proc.stdout.fileno()
        sel = selectors.DefaultSelector()
        sel.register(fd, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                if not sel.select(deadline - time.monotonic()):
                    continue
                chunk = os.read(fd, 65536)
                if not chunk:
                    return False
                self.pending += chunk
                if self._take_lines(until_line):
                    return True
            return False
        finally:
            sel.close()

    def _take_lines(self, until_line: str | None) -> bool:
        """Move complete lines from ``pending`` to ``output``; True at one with ``until_line``."""
        while b"\n" in self.pending:
            raw, self.pending = self.pending.split(b"\n", 1)
            self.output.append(raw.decode(errors="replace") + "\n")
            if until_line is not None and self.output[-1].startswith(until_line):
                return True
        return False

    def wait_ready(self, timeout_s: float) -> None:
        """Read its output until the ``ready:`` line; fail with the output if it ends first."""
        if not self._read("ready:", timeout_s):
            self.proc.kill()
            pytest.fail("launcher not ready:\n" + "".join(self.output), pytrace=False)

    def interrupt(self, timeout_s: float = 30.0) -> int:
        """Ctrl-C: SIGINT to the launcher; its exit status once it has stopped everything."""
        self.proc.send_signal(signal.SIGINT)
        self._read(None, timeout_s)
        self.output.append(self.pending.decode(errors="replace"))
        return self.proc.wait(timeout=timeout_s)


StartForeground = Callable[[str, list[str], dict[str, str]], Foreground]


@pytest.fixture
def start_foreground() -> Iterator[StartForeground]:
    """``start(autopilot, args, env)``: a launcher in the foreground; stopped at teardown.

    A test that fails before its own Ctrl-C still stops everything: SIGINT (the launcher stops
    its vehicles), SIGKILL only if that does not end it.
    """
    started: list[Foreground] = []

    def start(autopilot: str, args: list[str], env: dict[str, str]) -> Foreground:
        proc = subprocess.Popen(
            [BASH, str(SCRIPTS[autopilot]), *args],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            bufsize=0,
        )
        started.append(Foreground(proc, []))
        return started[-1]

    yield start
    for fg in started:
        if fg.proc.poll() is None:
            fg.proc.send_signal(signal.SIGINT)
            try:
                fg.proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                fg.proc.kill()
                fg.proc.communicate()
        if fg.proc.stdout is not None:
            fg.proc.stdout.close()


def read_run(state: Path) -> dict:
    return json.loads((state / "run.json").read_text())


def processes_of_run(run_id: str) -> list[str]:
    """``pid cmdline`` of every live process carrying ``FCDAPF_SITL_RUN=<run_id>``."""
    marker = f"{RUN_ENV}={run_id}".encode()
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if marker not in (proc / "environ").read_bytes().split(b"\0"):
                continue
            state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if state != "Z":
            found.append(f"{proc.name} {cmd}")
    return found


def mission_starts(mission: Path, n: int) -> list[list[str]]:
    """``start_positions.py`` rows: lat lon alt north east name."""
    out = subprocess.run(
        [sys.executable, str(SITL / "start_positions.py"), str(mission), str(n)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    return [line.split() for line in out.stdout.splitlines()]


RECORDER = '''#!{python}
"""Stand-in for {what}: records how it was started, then sends {what}'s HEARTBEAT.

RECORDER_MODE=silent: sends nothing; RECORDER_MODE=exit:N: exits with status N at once.
"""
import json, os, signal, socket, sys, time
from pymavlink.dialects.v20 import ardupilotmega as mavlink

record = {{"argv": sys.argv, "cwd": os.getcwd(),
          "env": {{k: v for k, v in os.environ.items() if k.startswith("PX4_")}},
          "wall_s": time.time()}}
with open(os.path.join(os.environ["RECORD_DIR"], "%d.json" % os.getpid()), "w") as fh:
    json.dump(record, fh)
args = sys.argv[1:]
{where}
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
mode = os.environ.get("RECORDER_MODE", "")
if mode.startswith("exit:"):  # a simulator that dies at start-up
    print("stand-in: giving up", flush=True)
    sys.exit(int(mode[5:]))
while mode == "silent":  # a simulator that never talks
    time.sleep(1)
mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
while True:
    msg = mavlink.MAVLink_heartbeat_message(2, {autopilot}, 0, 0, 3, 3)
    sock.sendto(msg.pack(mav), ("127.0.0.1", port))
    time.sleep(0.2)
'''
PX4_WHERE = "i = int(args[args.index('-i') + 1]); sysid, port = i + 1, 14540 + i  # PX4's rules"
SIM_VEHICLE_WHERE = (
    "sysid = int(args[args.index('--sysid') + 1]); "
    "port = int(args[args.index('--out') + 1].rsplit(':', 1)[1])"
)


def write_recorder(path: Path, what: str) -> Path:
    """An executable stand-in for ``px4`` or ``sim_vehicle.py`` at ``path``."""
    where, autopilot = (PX4_WHERE, 12) if what == "px4" else (SIM_VEHICLE_WHERE, 3)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        RECORDER.format(python=sys.executable, what=what, where=where, autopilot=autopilot)
    )
    path.chmod(0o755)
    return path


def records(record_dir: Path) -> list[dict]:
    """What each stand-in process recorded, in start order."""
    docs = [json.loads(p.read_text()) for p in record_dir.glob("*.json")]
    return sorted(docs, key=lambda d: d["wall_s"])

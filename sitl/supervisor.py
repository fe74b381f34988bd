"""Start the planned simulator processes, wait until the mission can hear them, stop them all.

Each instance runs in a session of its own (``setsid``): a Ctrl-C in the terminal reaches only
the launcher, which then stops the instances in order, and a stop signals the instance's whole
process group (PX4's startup shells, sim_vehicle.py's MAVProxy and arducopter), SIGTERM first,
SIGKILL after ``TERM_WAIT_S``. Each direct child also gets SIGTERM from the kernel if the
launcher dies without cleaning up (``PR_SET_PDEATHSIG``); ArduPilot SITL exits by itself when
its parent goes.

Everything the run knows is in ``<state>/run.json`` (launcher pid, per instance pid, process
group, port, log, spawn and first-HEARTBEAT wall times, status), rewritten on every change; each
process also carries ``FCDAPF_SITL_RUN=<run id>`` in its environment, so a check for leftovers
can find them even after the launcher is gone.
"""

from __future__ import annotations

import ctypes
import json
import logging
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from heartbeat_wait import Target, WaitAborted, wait_heartbeats
from instance_plan import InstancePlan, LaunchError, LaunchPlan
from port_check import PortNeed, busy_ports, px4_lock_holder

log = logging.getLogger(__name__)

TERM_WAIT_S = 5.0
"""Grace between SIGTERM and SIGKILL for each process group (wall s)."""
KILL_WAIT_S = 2.0
POLL_S = 0.1
RUN_ENV = "FCDAPF_SITL_RUN"
"""Environment variable marking every process of one launcher run."""
LOG_TAIL_LINES = 15
PR_SET_PDEATHSIG = 1


def proc_start_ticks(pid: int) -> int | None:
    """Kernel start time of ``pid`` (clock ticks after boot), None if gone or a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    if fields[0] == "Z":
        return None
    return int(fields[19])


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the launcher dies (Linux)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


def log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()[-lines:]
    except OSError:
        return f"(no log at {path})"
    return f"---- last lines of {path}:\n" + "\n".join(text) + "\n----"


class Interrupted(LaunchError):
    """A signal (Ctrl-C, SIGTERM) arrived while the instances were starting."""


@dataclass
class Running:
    plan: InstancePlan
    popen: subprocess.Popen[bytes]
    start_ticks: int | None
    spawn_wall_s: float
    first_heartbeat_wall_s: float | None = None


class Supervisor:
    """Runs one :class:`LaunchPlan`; ``stop_reason()`` says when a signal asked it to stop."""

    def __init__(
        self,
        plan: LaunchPlan,
        state: Path,
        timeout_s: float,
        run_id: str,
        stop_reason: Callable[[], str | None],
    ) -> None:
        self.plan = plan
        self.state = state
        self.timeout_s = timeout_s
        self.run_id = run_id
        self.stop_reason = stop_reason
        self.running: list[Running] = []
        self.status = "starting"
        self.started_wall_s = time.time()

    # ------------------------------------------------------------------ checks and state
    def check_free(self) -> None:
        """Refuse to start when a port or PX4 instance number is taken, naming the holder."""
        problems = busy_ports([n for p in self.plan.instances for n in p.ports])
        mission_ports = []
        for p in self.plan.instances:
            s = p.start
            purpose = f"mission port of {s.name}, sysid {s.sysid}"
            mission_ports.append(PortNeed("udp", p.mission_port, purpose))
            if p.px4_instance_lock is not None:
                holder = px4_lock_holder(p.px4_instance_lock)
                if holder is not None:
                    problems.append(
                        f"PX4 instance {p.px4_instance_lock} is already running "
                        f"(pid {holder} holds /tmp/px4_lock-{p.px4_instance_lock})"
                    )
        problems += [
            f"{text}: start the vehicles before the ground station"
            for text in busy_ports(mission_ports)
        ]
        if problems:
            raise LaunchError("cannot start: " + "; ".join(problems))

    def write_state(self) -> None:
        doc = {
            "run_id": self.run_id,
            "autopilot": self.plan.autopilot,
            "launcher_pid": os.getpid(),
            "launcher_start_ticks": proc_start_ticks(os.getpid()),
            "status": self.status,
            "started_wall_s": self.started_wall_s,
            "instances": [
                {
                    "index": r.plan.start.index,
                    "sysid": r.plan.start.sysid,
                    "name": r.plan.start.name,
                    "label": r.plan.label,
                    "pid": r.popen.pid,
                    "pgid": r.popen.pid,
                    "start_ticks": r.start_ticks,
                    "port": r.plan.mission_port,
                    "connection": f"udpin:127.0.0.1:{r.plan.mission_port}",
                    "lat_deg": r.plan.start.lat_deg,
                    "lon_deg": r.plan.start.lon_deg,
                    "log": str(r.plan.log_path),
                    "argv": list(r.plan.argv),
                    "spawn_wall_s": r.spawn_wall_s,
                    "first_heartbeat_wall_s": r.first_heartbeat_wall_s,
                }
                for r in self.running
            ],
        }
        tmp = self.state / "run.json.tmp"
        tmp.write_text(json.dumps(doc, indent=1))
        tmp.replace(self.state / "run.json")

    # ------------------------------------------------------------------ start
    def _spawn(self, p: InstancePlan) -> Running:
        if p.workdir.exists():
            shutil.rmtree(p.workdir)
        p.workdir.mkdir(parents=True)
        env = {**os.environ, **p.env, RUN_ENV: self.run_id}
        with p.log_path.open("ab") as out:
            out.write(f"=== {p.label}: {' '.join(p.argv)}\n".encode())
            out.flush()
            popen = subprocess.Popen(
                p.argv,
                cwd=p.workdir,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                preexec_fn=_die_with_parent,  # safe here: the launcher has no threads
            )
        r = Running(p, popen, proc_start_ticks(popen.pid), time.time())
        self.running.append(r)
        self.write_state()
        log.info(
            "%s: pid %d, sysid %d (%s), log %s",
            p.label,
            popen.pid,
            p.start.sysid,
            p.start.name,
            p.log_path,
        )
        return r

    def _dead_or_stopping(self) -> str | None:
        reason = self.stop_reason()
        if reason is not None:
            return f"interrupted ({reason})"
        for r in self.running:
            code = r.popen.poll()
            if code is not None:
                return f"{r.plan.label} exited with status {code}\n{log_tail(r.plan.log_path)}"
        return None

    def _wait(self, batch: list[Running]) -> None:
        targets = [
            Target(r.plan.start.index, r.plan.start.sysid, r.plan.mission_port, r.plan.label)
            for r in batch
        ]
        by_index = {r.plan.start.index: r for r in batch}

        def heard(t: Target, wall_s: float) -> None:
            r = by_index[t.index]
            r.first_heartbeat_wall_s = wall_s
            log.info(
                "%s: HEARTBEAT of sysid %d on udp %d after %.1f s",
                t.label,
                t.sysid,
                t.port,
                wall_s - r.spawn_wall_s,
            )

        try:
            wait_heartbeats(targets, self.timeout_s, self._dead_or_stopping, heard)
        except TimeoutError as exc:
            tails = "\n".join(
                log_tail(by_index[t.index].plan.log_path)
                for t in targets
                if by_index[t.index].first_heartbeat_wall_s is None
            )
            raise LaunchError(f"{exc}\n{tails}") from None
        except WaitAborted as exc:
            if self.stop_reason() is not None:
                raise Interrupted(str(exc)) from None
            raise LaunchError(str(exc)) from None
        except OSError as exc:
            raise LaunchError(f"cannot listen on a mission port: {exc}") from None
        finally:
            self.write_state()

    def start(self) -> None:
        """Start every instance and return once the mission ports heard all of them.

        On any failure (timeout, an instance exiting, a signal) everything started so far is
        stopped again before :class:`LaunchError` propagates.
        """
        self.write_state()
        try:
            if self.plan.one_by_one:
                for p in self.plan.instances:
                    self._wait([self._spawn(p)])
            else:
                self._wait([self._spawn(p) for p in self.plan.instances])
        except BaseException:
            self.status = "failed"
            self.stop()
            raise
        self.status = "up"
        self.write_state()

    def mark_ready(self) -> None:
        """Record ``ready`` once the launcher has told the user how to connect."""
        self.status = "ready"
        self.write_state()

    # ------------------------------------------------------------------ run and stop
    def supervise(self) -> int:
        """Block until a signal (exit 0) or an instance exiting (exit 1, the rest stopped)."""
        while True:
            reason = self.stop_reason()
            if reason is not None:
                log.info("%s: stopping the vehicles", reason)
                return 0 if self.stop() else 1
            for r in self.running:
                code = r.popen.poll()
                if code is not None:
                    log.error(
                        "%s exited with status %s; stopping the others\n%s",
                        r.plan.label,
                        code,
                        log_tail(r.plan.log_path),
                    )
                    self.status = "failed"
                    self.stop()
                    return 1
            time.sleep(POLL_S)

    def _group_alive(self, r: Running) -> bool:
        r.popen.poll()
        try:
            os.killpg(r.popen.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def _signal_groups(self, sig: int) -> None:
        for r in self.running:
            if self._group_alive(r):
                try:
                    os.killpg(r.popen.pid, sig)
                except ProcessLookupError:
                    pass

    def _wait_groups(self, seconds: float) -> list[Running]:
        deadline = time.monotonic() + seconds
        while True:
            alive = [r for r in self.running if self._group_alive(r)]
            if not alive or time.monotonic() >= deadline:
                return alive
            time.sleep(POLL_S)

    def stop(self) -> bool:
        """Stop every process group started; True if none is left."""
        self._signal_groups(signal.SIGTERM)
        alive = self._wait_groups(TERM_WAIT_S)
        if alive:
            log.warning(
                "still running after SIGTERM: %s; sending SIGKILL",
                ", ".join(r.plan.label for r in alive),
            )
            self._signal_groups(signal.SIGKILL)
            alive = self._wait_groups(KILL_WAIT_S)
        for r in self.running:
            r.popen.poll()
            if r.plan.px4_instance_lock is not None:
                _remove_px4_socket(r.plan.px4_instance_lock)
        if self.status != "failed":
            self.status = "stopped" if not alive else "stop-failed"
        self.write_state()
        for r in alive:
            log.error("could not stop %s (process group %d)", r.plan.label, r.popen.pid)
        return not alive


def _remove_px4_socket(instance: int) -> None:
    """PX4 leaves /tmp/px4-sock-<i> behind; remove ours once no PX4 holds the instance."""
    sock = Path(f"/tmp/px4-sock-{instance}")
    try:
        if (
            sock.is_socket()
            and sock.stat().st_uid == os.getuid()
            and px4_lock_holder(instance) is None
        ):
            sock.unlink()
    except OSError:
        pass

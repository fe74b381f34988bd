"""``--detach`` and ``--stop``: a launcher that outlives the terminal, and how to end it.

``--detach`` starts the same launcher again in a session of its own with its output in
``<state>/launcher.log``, shows that log until ``<state>/run.json`` says ``ready`` (exit 0) or
the launcher ends (its exit status), and leaves it running. ``--stop`` sends that launcher
SIGTERM, which stops its vehicles as Ctrl-C does, and then makes sure that no process recorded
in ``run.json`` is left (only processes whose pid *and* kernel start time still match).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from supervisor import KILL_WAIT_S, TERM_WAIT_S, proc_start_ticks

log = logging.getLogger(__name__)

STOP_WAIT_S = 2 * TERM_WAIT_S + KILL_WAIT_S + 5.0
"""How long ``--stop`` waits for the launcher to stop its vehicles (wall s)."""
POLL_S = 0.1


def read_run(state: Path) -> dict[str, Any] | None:
    try:
        return json.loads((state / "run.json").read_text())
    except (OSError, ValueError):
        return None


def _alive(pid: int | None, ticks: int | None) -> bool:
    return pid is not None and ticks is not None and proc_start_ticks(pid) == ticks


def running_launcher(state: Path) -> int | None:
    """Pid of a launcher still running from ``state``, else None."""
    doc = read_run(state)
    if doc is None:
        return None
    pid, ticks = doc.get("launcher_pid"), doc.get("launcher_start_ticks")
    return pid if _alive(pid, ticks) and pid != os.getpid() else None


def _leftovers(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return [i for i in doc.get("instances", []) if _alive(i.get("pid"), i.get("start_ticks"))]


def _wait(predicate: Any, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        time.sleep(POLL_S)
    return True


def stop(state: Path) -> int:
    """Stop the launcher of ``state`` and its vehicles; 0 when nothing of it is left."""
    doc = read_run(state)
    if doc is None:
        log.info("nothing recorded in %s: nothing to stop", state)
        return 0
    pid = running_launcher(state)
    if pid is not None:
        log.info("stopping launcher pid %d (%s)", pid, state)
        os.kill(pid, signal.SIGTERM)
        if not _wait(lambda: running_launcher(state) is None, STOP_WAIT_S):
            log.error("launcher pid %d did not stop within %.0f s", pid, STOP_WAIT_S)
            return 1
        doc = read_run(state) or doc
    left = _leftovers(doc)
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for inst in left:
            try:
                os.killpg(inst["pgid"], sig)
            except (ProcessLookupError, PermissionError):
                pass
        if _wait(lambda: not _leftovers(doc), TERM_WAIT_S):
            break
    left = _leftovers(doc)
    if left:
        log.error("still running: %s", ", ".join(f"{i['label']} pid {i['pid']}" for i in left))
        return 1
    log.info("stopped (logs kept in %s)", state)
    return 0


def detach(argv: list[str], state: Path) -> int:
    """Run ``argv`` minus ``--detach`` in the background; return once its vehicles are up."""
    args = [a for a in argv if a != "--detach"]
    logfile = state / "launcher.log"
    run_json = state / "run.json"
    run_json.unlink(missing_ok=True)
    with logfile.open("wb") as out:
        child = subprocess.Popen(
            [sys.executable, *args],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    shown = 0

    def show() -> None:
        nonlocal shown
        try:
            data = logfile.read_bytes()
        except OSError:
            return
        sys.stdout.write(data[shown:].decode(errors="replace"))
        sys.stdout.flush()
        shown = len(data)

    try:
        while True:
            show()
            doc = read_run(state)
            if doc is not None and doc.get("status") == "ready":
                show()
                print(f"detached: launcher pid {child.pid}, log {logfile}")
                return 0
            code = child.poll()
            if code is not None:
                show()
                return code
            time.sleep(POLL_S)
    except KeyboardInterrupt:
        child.send_signal(signal.SIGTERM)
        child.wait()
        show()
        return 130

"""The built-in emulator in a process of its own (``fcdapf-sitl --config``), for conformance runs.

The conformance client reads PX4's full default telemetry (about 250 messages per vehicle second,
2500 per wall second at 10x); an emulator sharing the client's interpreter cannot keep that pace,
so it runs as users run it: the CLI, on loopback ports chosen here, on the transports the real
autopilots use (PX4: UDP to the client's port; ArduPilot: SERIAL0 as UDP output).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from fcdapf_mav.emulator.harness import free_udp_ports

START_TIMEOUT_S = 60.0


@contextlib.contextmanager
def emulator_process(
    autopilot: str, workdir: Path, **config: Any
) -> Iterator[tuple[str, subprocess.Popen[str]]]:
    """Run ``fcdapf-sitl`` with one vehicle; yield (pymavlink connection string, process).
    ``config``: further ``EmulatorConfig`` fields (JSON-able). Stops it (SIGTERM) on exit and
    fails if it did not exit cleanly."""
    port = free_udp_ports(1)[0]
    cfg: dict[str, Any] = {"n_vehicles": 1, "autopilot": autopilot, **config}
    if autopilot == "px4":
        cfg.setdefault("remote_ports", [port])
        cfg.setdefault("local_port_base", 0)
    else:
        cfg.setdefault("base_port", 0)
        cfg.setdefault("udp_out_base", port)
    path = workdir / f"emulator-{autopilot}.json"
    path.write_text(json.dumps(cfg))
    out_path = workdir / f"emulator-{autopilot}.out"
    out = out_path.open("w+")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fcdapf_mav.emulator.cli",
            "--config",
            str(path),
            "--log-level",
            "WARNING",
        ],
        stdout=subprocess.PIPE,
        stderr=out,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        conn = _wait_connection(proc, autopilot, out_path)
        yield conn, proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        if proc.stdout is not None:
            proc.stdout.close()
        out.close()
    if proc.returncode != 0:
        raise AssertionError(
            f"fcdapf-sitl exited {proc.returncode}: {out_path.read_text()[-2000:]}"
        )


def _wait_connection(proc: subprocess.Popen[str], autopilot: str, log: Path) -> str:
    """Read the CLI's 'vehicle 1: <link> <conn>, ...' line; the UDP link's connection string."""
    assert proc.stdout is not None
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("vehicle 1:"):
            links = dict(item.strip().split(" ", 1) for item in line.split(":", 1)[1].split(","))
            return links["offboard" if autopilot == "px4" else "udp_out"]
    raise AssertionError(f"fcdapf-sitl did not start: {log.read_text()[-2000:]}")


__all__ = ["emulator_process"]

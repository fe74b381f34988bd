"""The emulator as a child process of the ground station, driven over its stdin / stdout.

    python -m fcdapf_mav.emulator.child      # started by fcdapf-gcs --emulator-process

Why a process of its own: a hundred vehicles' physics, telemetry encoding and sockets take most
of a core, and in the ground station's process they share its interpreter lock with a hundred
link threads and the planner, so neither keeps real time (docs/performance-gcs.md). In a process
of its own the emulator runs on its own clock like real vehicles, and the ground station talks
to it only over MAVLink on loopback, as it would to PX4 SITL.

The protocol is one JSON object per line, so the config (signing key included) never touches a
file or the command line:

* parent -> child, first line: the ``EmulatorConfig`` fields (``EmulatorConfig.from_mapping``);
* child -> parent: ``{"ready": true, "connections": [...], "time_s": t}`` once every endpoint is
  bound, or ``{"error": "..."}`` and exit 2;
* then each parent line is a request, answered by one line: ``{"op": "world"}`` starts the
  traffic epoch now (``{"world_s": t}``), ``{"op": "stats"}`` returns the scheduler's counters
  (``{"vehicle_time_s", "wall_time_s", "lag_resets", "ticks", "cpu_s"}``, the last the
  child's processor time);
* end of stdin (the parent closed it, or died): the emulator stops and the child exits 0.
"""

from __future__ import annotations

import json
import sys
import time
from typing import IO, Any

from fcdapf_mav.emulator.config import EmulatorConfig
from fcdapf_mav.emulator.emulator import Emulator
from fcdapf_mav.emulator.errors import EmulatorConfigError, EmulatorError


def _reply(out: IO[str], obj: dict[str, Any]) -> None:
    out.write(json.dumps(obj) + "\n")
    out.flush()


def _answer(emu: Emulator, request: dict[str, Any]) -> dict[str, Any]:
    op = request.get("op")
    if op == "world":
        return {"world_s": emu.set_traffic_epoch()}
    if op == "stats":
        st = emu.stats()
        return {
            "vehicle_time_s": st.vehicle_time_s,
            "wall_time_s": st.wall_time_s,
            "lag_resets": st.lag_resets,
            "ticks": st.ticks,
            "cpu_s": time.process_time(),
        }
    return {"error": f"unknown request {request!r}; expected op 'world' or 'stats'"}


def serve(inp: IO[str], out: IO[str]) -> int:
    """Read the config from ``inp``, run the emulator and answer requests until ``inp`` ends;
    returns the exit code (0, or 2 for a bad config / an endpoint that cannot be bound)."""
    first = inp.readline()
    try:
        data = json.loads(first)
        if not isinstance(data, dict):
            raise EmulatorConfigError("config line", first.strip(), "a JSON object")
        config = EmulatorConfig.from_mapping(data, where="config line")
        emu = Emulator(config).start()
    except (ValueError, EmulatorError, OSError) as exc:  # JSONDecodeError is a ValueError
        _reply(out, {"error": f"{type(exc).__name__}: {exc}"})
        return 2
    try:
        _reply(out, {"ready": True, "connections": emu.connection_strings(), "time_s": emu.time_s})
        for line in inp:
            if not line.strip():
                continue
            try:
                request = json.loads(line)
            except ValueError as exc:
                _reply(out, {"error": f"a JSON request per line: {exc}"})
                continue
            _reply(out, _answer(emu, request if isinstance(request, dict) else {}))
    finally:
        emu.stop()
    return 0


def main() -> int:
    """Entry point of the child process."""
    return serve(sys.stdin, sys.stdout)


if __name__ == "__main__":  # pragma: no cover - run as a child by gcs.emulator_process
    sys.exit(main())

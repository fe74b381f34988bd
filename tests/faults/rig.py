"""The fault rig: built-in emulator -> fcdapf-relay -> ground station, all real UDP on loopback.

Used by the fault tests (``conftest.py``) and by ``benchmarks/bench_faults.py``.

As a user would set it up against PX4 SITL (``v_formation_px4_sitl.yaml`` pointed at the relay):
the emulator runs apart (external vehicles: the ground station follows their ``time_boot_ms``),
each vehicle sends to a port the relay listens on, and the relay forwards to the port the mission
names. A test starts the run in a thread, waits for the planning phase, applies faults through
the relay's API and then judges the run, the emulator's own view of every vehicle and the files
of the run folder.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fcdapf_mav.emulator import GeoPoint
from fcdapf_mav.emulator.harness import held_udp_ports
from fcdapf_mav.gcs.mission import Mission, parse_mission
from fcdapf_mav.gcs.runner import Runner, RunResult
from fcdapf_mav.gcs.status import StatusBoard
from fcdapf_mav.relay import LinkConfig, Relay, RelayConfig

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
SPEEDUP = 5.0
"""Vehicle seconds per wall second: emulator, relay and ground station share two cores with
the rest of the suite; 5x keeps the 20 Hz setpoint stream at 100 Hz wall with margin."""
RUN_WALL_LIMIT_S = 120.0
"""Wall seconds a run of this suite may take at most: the backstop that turns a run that does
not end by itself into a failure instead of a hang (never a measure of speed)."""


class StateTimeout(AssertionError):
    """A state a fault test waited on never came."""


def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Wait on a state (not on time); raise :class:`StateTimeout` naming ``what``."""
    ev = threading.Event()
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise StateTimeout(f"timed out after {timeout_s:g} s waiting for {what}")
        ev.wait(0.005)


class PlanningWatch(StatusBoard):
    """Quiet status board that records the vehicle time of each planning tick (s)."""

    def __init__(self) -> None:
        super().__init__(quiet=True)
        self.plan_t_s = -1.0
        self.events: list[str] = []

    def update(self, phase: str, t_s: float, rows: Any, in_formation: int) -> None:
        if phase in ("plan", "hold formation"):
            self.plan_t_s = t_s

    def event(self, text: str) -> None:
        self.events.append(text)


@dataclass
class Rig:
    """One run behind the relay (see the module docstring)."""

    fleet: Any
    relay: Relay
    mission: Mission
    runner: Runner
    watch: PlanningWatch
    result: RunResult | None = None
    wall_s: float = 0.0
    _thread: threading.Thread | None = field(default=None, repr=False)
    _held: contextlib.ExitStack = field(default_factory=contextlib.ExitStack, repr=False)
    """The ground station's ports, held from the rig's making to the run's start: the emulator
    and the relay bind their own sockets with port 0 meanwhile (``held_udp_ports``)."""

    def start(self) -> Rig:
        self._held.close()

        def go() -> None:
            t0 = time.monotonic()
            self.result = self.runner.run()
            self.wall_s = time.monotonic() - t0

        self._thread = threading.Thread(target=go, name="rig-runner", daemon=True)
        self._thread.start()
        return self

    def planning_at(self, t_s: float) -> None:
        """Wait until the planning loop has passed ``t_s`` of vehicle time; a run that ends
        before fails the wait at once, with its reason."""

        def reached() -> bool:
            if self.watch.plan_t_s >= t_s:
                return True
            assert self._thread is not None and self._thread.is_alive(), (
                f"the run ended before planning time {t_s:g} s: "
                f"{self.result.reason if self.result else 'no result'}"
            )
            return False

        wait_for(reached, 90.0, f"planning time {t_s:g} s")

    def fleet_time_s(self) -> float:
        """The ground station's run clock now (s)."""
        return self.runner.clock.now_s()

    def finish(self) -> RunResult:
        """Wait for the run to end by itself (bounded) and return its result."""
        assert self._thread is not None
        self._thread.join(RUN_WALL_LIMIT_S)
        assert not self._thread.is_alive(), f"run did not end within {RUN_WALL_LIMIT_S:g} s wall"
        assert self.result is not None
        return self.result

    def link(self, name: str) -> Any:
        return next(lk for lk in self.runner.links if lk.config.name == name)


def mission_behind_relay(
    relay_ports: list[int], tmp_path: Path, **changes: Any
) -> tuple[Mission, Mission]:
    """(the emulator's mission, the ground station's mission pointed at ``relay_ports``)."""
    doc = yaml.safe_load((MISSIONS / "v_formation.yaml").read_text())
    doc["log"] = {"dir": str(tmp_path / "runs")}
    doc.setdefault("timeouts", {})["formation_s"] = 90.0
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(doc.get(key), dict):
            doc[key] = {**doc[key], **value}
        else:
            doc[key] = value
    emu_mission = parse_mission(doc, str(MISSIONS / "test.yaml"), MISSIONS)
    ext = dict(doc)
    ext["vehicles"] = [
        {"name": v["name"], "sysid": k + 1, "connection": f"udpin:127.0.0.1:{relay_ports[k]}"}
        for k, v in enumerate(doc["scenario"]["vehicles"])
    ]
    return emu_mission, parse_mission(ext, str(MISSIONS / "test.yaml"), MISSIONS)


def make_rig(
    start_fleet: Callable[..., Any],
    tmp_path: Path,
    speedup: float = SPEEDUP,
    emulator: dict[str, Any] | None = None,
    seed: int = 1,
    **changes: Any,
) -> Rig:
    """Emulator (started by ``start_fleet(n=..., speedup=..., **config)``), relay and runner,
    not started; ``changes`` are mission keys."""
    held = contextlib.ExitStack()
    gcs_ports = list(held.enter_context(held_udp_ports(3)))
    emu_mission, mission = mission_behind_relay(gcs_ports, tmp_path, **changes)
    h = emu_mission.home
    fleet = start_fleet(
        n=3,
        speedup=speedup,
        home=GeoPoint(h.lat_deg, h.lon_deg, h.alt_m),
        starts_ned_m=tuple((float(n), float(e), 0.0) for n, e in emu_mission.scenario.starts_ne_m),
        local_origin="home",
        **(emulator or {}),
    )
    vehicle_ports = [int(c.rsplit(":", 1)[1]) for c in fleet.connection_strings]
    relay = Relay(
        RelayConfig(
            links=tuple(
                LinkConfig(listen=vp, gcs=gp, name=v.name)
                for vp, gp, v in zip(vehicle_ports, gcs_ports, mission.vehicles, strict=True)
            ),
            seed=seed,
            events_path=tmp_path / "relay-events.jsonl",
        )
    ).start()
    watch = PlanningWatch()
    runner = Runner(mission, speedup=speedup, status=watch, record_setpoint_times=True)
    return Rig(fleet, relay, mission, runner, watch, _held=held)


def close_rig(r: Rig) -> None:
    """Interrupt a run still going (bounded) and stop the relay."""
    r._held.close()
    if r._thread is not None and r._thread.is_alive():
        r.runner.interrupt()
        r._thread.join(RUN_WALL_LIMIT_S)
    r.relay.stop()

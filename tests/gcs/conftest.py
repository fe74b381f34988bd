"""Test helpers for the ground station.

* :class:`Flights` (fixture ``flights``): missions flown end to end by the real runner against the
  real built-in emulator over loopback UDP (lockstep, or on the emulator's own clock at
  ``SPEEDUP`` x real time), each flown once per test session and shared by the tests that check
  different things about the same run.
* :class:`ScriptedVehicle` (fixture ``scripted``): a scripted MAVLink peer on a real loopback UDP
  socket, kept only for protocol transcripts the emulator cannot produce on demand - acks that
  get lost, or a chosen MAV_RESULT for any command. It has no flight dynamics; its clock is the
  wall clock and the link under test uses ``ScaledClock(1)``.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.gcs.mission import Mission, parse_mission
from fcdapf_mav.gcs.runner import Runner, RunResult
from fcdapf_mav.gcs.status import StatusBoard

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
SPEEDUP = 4.0
"""Vehicle seconds per wall second of the runs that leave the emulator on its own clock
(``fly(..., lockstep=False)``, what ``fcdapf-gcs --wall-clock`` does): the in-process emulator
and ground station share one interpreter, and on 2 cores such a run formed at 8x and failed at
16x, so 4x keeps a factor of two of margin below the last speed-up seen to hold. Lockstep runs
cannot lose the flight to speed (vehicle time waits for the ground station) and use their own
``LOCKSTEP_PACE``."""
LOCKSTEP_PACE = 12.0
"""Lockstep runs: pace of the connect / take-off / landing phases (planning runs as fast as the
lockstep round trips allow)."""
FORMATION_TIMEOUT_S = 60.0
"""Vehicle seconds the test runs allow to reach formation (the offline simulator needs 15-35)."""


def mission_doc(name: str, algorithm: str | None = None, **changes: Any) -> dict[str, Any]:
    """A shipped mission as a mapping: the algorithm set, the formation timeout shortened,
    top-level keys replaced by ``changes``."""
    doc = yaml.safe_load((MISSIONS / name).read_text())
    if algorithm is not None:
        doc["scenario"]["algorithm"]["name"] = algorithm
    doc.setdefault("timeouts", {})["formation_s"] = FORMATION_TIMEOUT_S
    doc.update(changes)
    return doc


def load(doc: dict[str, Any], log_dir: Path) -> Mission:
    """Validate ``doc`` with its log folder set to ``log_dir``."""
    doc = dict(doc, log={"dir": str(log_dir)})
    return parse_mission(doc, str(MISSIONS / "test.yaml"), MISSIONS)


class PhaseWatch(StatusBoard):
    """A quiet status board that sets :attr:`planning` when the planning loop first reports."""

    def __init__(self) -> None:
        super().__init__(quiet=True)
        self.planning = threading.Event()

    def update(self, phase: str, t_s: float, rows: Any, in_formation: int) -> None:
        if phase == "plan":
            self.planning.set()


@dataclass
class Flight:
    """One end-to-end run and the emulator's view of its vehicles after it."""

    mission: Mission
    runner: Runner
    result: RunResult
    statuses: list[Any]
    """``emulator.vehicle_status(i)`` of every vehicle once the run was over."""


def fly(
    mission: Mission,
    speedup: float = SPEEDUP,
    lockstep: bool = False,
    paced_lockstep: bool = False,
    pace: bool = False,
    **emulator_options: Any,
) -> Flight:
    """Fly ``mission`` against the built-in emulator (``emulator_options``: EmulatorConfig).

    ``paced_lockstep``: lockstep the way MAVSDK links fly it (a pacer outside planning), not on
    the event-driven driver. ``pace``: the event-driven driver keeps vehicle time at most
    ``speedup`` x the wall clock (``fcdapf-gcs --speedup K``)."""
    runner = Runner(
        mission,
        speedup=speedup,
        emulator_options=emulator_options,
        record_setpoint_times=True,
        lockstep=lockstep,
        paced_lockstep=paced_lockstep,
        pace=pace,
    )
    result = runner.run()
    emu = runner.emulator.emulator
    statuses = [emu.vehicle_status(i) for i in range(len(mission.vehicles))]
    return Flight(mission, runner, result, statuses)


class Flights:
    """Missions flown once per session: ``get("v_formation.yaml", "fcdapf", lockstep=True)``.

    Lockstep runs (the runner steps the emulator's clock while planning) are deterministic and
    compare with the offline simulator; wall-clock runs at ``SPEEDUP`` are what the CLI does.
    """

    def __init__(self, base: Path) -> None:
        self.base = base
        self._done: dict[tuple[str, str, bool], Flight] = {}

    def get(self, name: str, algorithm: str, lockstep: bool) -> Flight:
        key = (name, algorithm, lockstep)
        if key not in self._done:
            mode = "lockstep" if lockstep else "wall"
            log_dir = self.base / f"{Path(name).stem}-{algorithm}-{mode}"
            mission = load(mission_doc(name, algorithm), log_dir)
            pace = LOCKSTEP_PACE if lockstep else SPEEDUP
            self._done[key] = fly(mission, pace, lockstep)
        return self._done[key]


@pytest.fixture(scope="session")
def flights(tmp_path_factory: pytest.TempPathFactory) -> Flights:
    return Flights(tmp_path_factory.mktemp("flights"))


PX4_LOITER = (4 << 16) | (3 << 24)
PX4_OFFBOARD = 6 << 16
PX4_TAKEOFF = (4 << 16) | (2 << 24)
PX4_LAND = (4 << 16) | (6 << 24)


@dataclass
class Script:
    """How the scripted vehicle answers: MAV_RESULT per command id, acks to drop first."""

    results: dict[int, int] = field(default_factory=dict)
    drop_acks: dict[int, int] = field(default_factory=dict)
    autopilot: int = 12
    armable_after_s: float = 0.0
    offboard_allowed: bool = True


class ScriptedVehicle:
    """PX4-like scripted vehicle: heartbeat 10 Hz, telemetry 20 Hz, instant takeoff/landing."""

    def __init__(
        self,
        sysid: int = 1,
        script: Script | None = None,
        start_ne_m: tuple[float, float] = (0.0, 0.0),
        speed_m_s: float = 5.0,
    ) -> None:
        self.sysid = sysid
        self.speed_m_s = speed_m_s
        self.target: list[float] | None = None
        self.script = script or Script()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink2.MAVLink(None, sysid, 1)
        self.parser = mavlink2.MAVLink(None, 0, 0)
        self.peer: tuple[str, int] | None = None
        self.armed = False
        self.custom_mode = PX4_LOITER
        self.pos = [float(start_ne_m[0]), float(start_ne_m[1]), 0.0]
        self.vel = [0.0, 0.0, 0.0]
        self.received: list[object] = []
        self.takeoff_alt_m = 2.5
        self.gcs_heartbeats = 0
        self.sent = 0
        """Frames sent to the ground station."""
        self.t0 = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @property
    def connection(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def start(self) -> ScriptedVehicle:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()

    def _send(self, msg: object) -> None:
        if self.peer is not None:
            self.sock.sendto(msg.pack(self.mav), self.peer)
            self.sent += 1

    def _run(self) -> None:
        next_hb = next_tm = 0.0
        while not self._stop.is_set():
            now = time.monotonic() - self.t0
            try:
                data, addr = self.sock.recvfrom(65535)
                self.peer = addr
                for m in self.parser.parse_buffer(data) or []:
                    self._handle(m)
            except TimeoutError:
                pass
            except OSError:
                break
            if now >= next_hb:
                next_hb = now + 0.1
                base = 1 | (128 if self.armed else 0)
                self._send(
                    self.mav.heartbeat_encode(
                        2, self.script.autopilot, base, self.custom_mode, 4 if self.armed else 3
                    )
                )
            if now >= next_tm:
                next_tm = now + 0.05
                self._follow(0.05)
                ms = int(now * 1000)
                ok = now >= self.script.armable_after_s
                health = 0x10000020 if ok else 0x20
                self._send(
                    self.mav.sys_status_encode(
                        0x10000020, 0x10000020, health, 0, 12000, -1, -1, 0, 0, 0, 0, 0, 0
                    )
                )
                self._send(
                    self.mav.gps_raw_int_encode(
                        ms * 1000, 3 if ok else 1, 0, 0, 0, 100, 100, 0, 0, 10
                    )
                )
                self._send(self.mav.local_position_ned_encode(ms, *self.pos, *self.vel))
                self._send(self.mav.extended_sys_state_encode(0, 2 if self.pos[2] < -0.2 else 1))

    def _follow(self, dt: float) -> None:
        """In OFFBOARD, move toward the position setpoint at most ``speed_m_s`` (kinematic)."""
        if self.custom_mode != PX4_OFFBOARD or self.target is None:
            self.vel = [0.0, 0.0, 0.0]
            return
        d = [self.target[k] - self.pos[k] for k in range(3)]
        norm = sum(x * x for x in d) ** 0.5
        step = min(norm, self.speed_m_s * dt)
        if norm > 1e-9:
            self.pos = [self.pos[k] + d[k] / norm * step for k in range(3)]
            self.vel = [d[k] / norm * step / dt for k in range(3)]
        else:
            self.vel = [0.0, 0.0, 0.0]

    def _handle(self, m: object) -> None:
        self.received.append(m)
        t = m.get_type()
        if t == "SET_POSITION_TARGET_LOCAL_NED":
            self.target = [m.x, m.y, m.z]
        if t == "HEARTBEAT":
            self.gcs_heartbeats += 1
        elif t == "PARAM_SET":
            self.takeoff_alt_m = float(m.param_value)
            self._send(
                self.mav.param_value_encode(
                    m.param_id.encode() if isinstance(m.param_id, str) else m.param_id,
                    m.param_value,
                    9,
                    1,
                    0,
                )
            )
        elif t == "COMMAND_LONG" and m.target_system in (0, self.sysid):
            if self.script.drop_acks.get(m.command, 0) > 0:
                self.script.drop_acks[m.command] -= 1
                return
            result = self.script.results.get(m.command, 0)
            if m.command == 176 and int(m.param2) == 6 and not self.script.offboard_allowed:
                result = 1
            if result == 0:
                if m.command == 400:
                    self.armed = m.param1 == 1
                elif m.command == 22:
                    self.pos[2] = -self.takeoff_alt_m
                    self.custom_mode = PX4_LOITER
                elif m.command == 21:
                    self.pos[2] = 0.0
                    self.armed = False
                    self.custom_mode = PX4_LAND
                elif m.command == 176:
                    self.custom_mode = (int(m.param2) << 16) | (int(m.param3) << 24)
            self._send(
                self.mav.command_ack_encode(
                    m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
                )
            )


@pytest.fixture
def scripted() -> Iterator[type[ScriptedVehicle]]:
    made: list[ScriptedVehicle] = []

    class _Factory(ScriptedVehicle):
        def __init__(self, *a: object, **k: object) -> None:
            super().__init__(*a, **k)
            made.append(self)

    yield _Factory
    for v in made:
        v.stop()

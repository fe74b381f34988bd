"""The one place where the ground station meets the built-in emulator (``fcdapf_mav.emulator``).

For a mission without connection strings the run starts the emulator in-process with:

* one vehicle per scenario vehicle, system id ``i + 1``, standing at the scenario's start point
  and reporting LOCAL_POSITION_NED in the map frame (``local_origin="home"``; the mission's
  ``home`` is the map origin's geodetic position, PX4 SITL's default home if none);
* PX4 flavour: each vehicle sending to its own loopback UDP port, which the ground station
  listens on (``udpin:127.0.0.1:P``), as PX4 SITL's offboard link does; ArduPilot flavour: a TCP
  server per vehicle (``tcp:127.0.0.1:P``), as ArduPilot SITL's SERIAL0;
* the scenario's moving obstacles as ADSB_VEHICLE traffic (ICAO
  ``scenario_adapter.ADSB_ICAO_BASE + j`` for moving obstacle ``j``, at flight altitude), waiting
  at their first waypoint until :meth:`EmulatorHandle.start_world` (the planning start: the
  scenario's ``t = 0``);
* pacing at ``speedup`` x real time; the ground station's clock reads the emulator's vehicle
  time, so every timeout, retry and rate of the ground station follows it.

Test hooks (``refuse_arm``, ``refuse_offboard``, parameters, ...) pass through as
``EmulatorConfig`` fields in ``options``.

**Lockstep** (``lockstep=True``): the emulator runs on its manual clock. With ``paced=False``
it stands still until the ground station's driver (``gcs.lockstep.Lockstep``, which reads this
handle as its ``World``: tick, byte counters, pass listener) advances it whenever everything at
the current instant was handled: deterministic from the first heartbeat to the last landing.
Paced (MAVSDK links): a :class:`Pacer` thread advances it tick by tick at ``speedup`` x real
time while the vehicles connect, take off and land; during planning the runner owns time
instead (:meth:`EmulatorHandle.take_time`): it advances the emulator one planning period, waits
until every link has that instant's telemetry, plans, and waits until every vehicle has applied
the new setpoint before advancing again.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from fcdapf_mav.gcs.clock import Clock, SourceClock
from fcdapf_mav.gcs.errors import GcsError
from fcdapf_mav.geo import GeoPoint

if TYPE_CHECKING:
    from fcdapf_mav.emulator.config import EmulatorConfig
    from fcdapf_mav.emulator.emulator import Emulator
    from fcdapf_mav.emulator.traffic import TrafficSpec
    from fcdapf_mav.gcs.links.base import VehicleLink
    from fcdapf_mav.gcs.lockstep import CountedLink
    from fcdapf_mav.gcs.mission import Mission

logger = logging.getLogger(__name__)

LOCKSTEP_TICK_S = 0.01
"""The emulator's scheduler tick (``EmulatorConfig.tick_s`` default): the telemetry period the
runner asks for in lockstep, one LOCAL_POSITION_NED per tick."""
LOCKSTEP_WAIT_S = 10.0
"""Lockstep: wall seconds to wait for a tick's telemetry or a setpoint's application."""
TRAFFIC_WAIT_EPOCH_S = 1.0e9
"""Traffic epoch before the planning start: far ahead, so every target waits at its first
waypoint until :meth:`EmulatorHandle.start_world` moves the epoch to the planning start."""


class EmulatorUnavailable(GcsError):
    """The built-in emulator cannot be started for this mission (import error, bad option)."""


class Pacer:
    """Advances a manual-clock emulator at ``speedup`` x real time until paused or stopped."""

    def __init__(self, emulator: Emulator, speedup: float) -> None:
        self.emulator = emulator
        self.speedup = speedup
        self._run = threading.Event()
        self._stop = threading.Event()
        self._idle = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start pacing (a thread)."""
        self._run.set()
        self._thread = threading.Thread(target=self._loop, name="emulator-pacer", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        tick = self.emulator.config.tick_s
        while not self._stop.is_set():
            if not self._run.is_set():
                self._idle.set()
                self._run.wait(0.05)
                continue
            self._idle.clear()
            if not self._run.is_set():
                continue
            try:
                self.emulator.advance(tick)
            except Exception:  # the emulator stopped under us (shutdown)
                if not self._stop.is_set():
                    logger.exception("emulator pacer")
                break
            self._stop.wait(tick / self.speedup)
        self._idle.set()

    def pause(self) -> None:
        """Stop advancing; returns once no advance is in progress."""
        self._run.clear()
        if self._thread is not None and self._thread.is_alive():
            self._idle.wait(5.0)

    def resume(self) -> None:
        """Advance again."""
        self._run.set()

    def stop(self) -> None:
        """End the thread."""
        self._stop.set()
        self._run.set()
        if self._thread is not None:
            self._thread.join(5.0)


@dataclass
class EmulatorHandle:
    """A running emulator: GCS-side endpoints and system ids per vehicle, its clock, stop()."""

    emulator: Emulator
    connections: list[str]
    sysids: list[int]
    clock: Clock
    home: GeoPoint
    """Geodetic position of the map origin (``fcdapf_mav.geo.GeoPoint``)."""
    pacer: Pacer | None = field(default=None)
    """Lockstep only: advances the manual clock outside the planning phase."""
    max_batch_ticks: int = field(default=0, init=False)
    """Ticks one scheduler pass runs before it flushes: the longest step that no client sees
    half of (the emulator's ``MAX_TICKS_PER_PASS``)."""

    def __post_init__(self) -> None:
        from fcdapf_mav.emulator.emulator import MAX_TICKS_PER_PASS

        self.max_batch_ticks = MAX_TICKS_PER_PASS

    @property
    def lockstep(self) -> bool:
        """True when the paced lockstep runs: the runner steps the emulator's clock while
        planning, a pacer the rest of the time."""
        return self.pacer is not None

    def start_world(self) -> float:
        """Start the world's clock (moving obstacles leave their first waypoint); returns the
        emulator's vehicle time of that instant (s)."""
        return float(self.emulator.set_traffic_epoch())

    def vehicle_time_s(self) -> float:
        """The emulator's vehicle time (s since it started)."""
        return float(self.emulator.time_s)

    def take_time(self) -> None:
        """Lockstep: the caller advances the clock from now on (see :meth:`advance`)."""
        if self.pacer is not None:
            self.pacer.pause()
            hold = getattr(self.clock, "hold", None)
            if hold is not None:
                hold()

    def release_time(self) -> None:
        """Lockstep: the pacer advances the clock again."""
        if self.pacer is not None:
            release = getattr(self.clock, "release", None)
            if release is not None:
                release()
            self.pacer.resume()

    def advance(self, seconds: float) -> float:
        """Lockstep: run ``seconds`` of vehicle time now; returns the new vehicle time (s)."""
        return float(self.emulator.advance(seconds))

    def setpoint_applied(self, i: int, t_s: float, pos_ned_m: np.ndarray) -> bool:
        """Whether vehicle ``i`` applied a position setpoint ``pos_ned_m`` at or after its
        vehicle time ``t_s`` (lockstep handshake; float32 precision on the wire)."""

        def check(emu: Emulator) -> bool:
            v = emu.vehicles[i]
            sp = v.setpoint
            if sp is None or sp.pos_ned is None or v.setpoint_t < t_s - 1e-9:
                return False
            return bool(np.allclose(sp.pos_ned, pos_ned_m, atol=1e-3))

        return bool(self.emulator.call(check))

    def await_tick_telemetry(
        self, links: Sequence[VehicleLink], interrupt: threading.Event
    ) -> None:
        """Lockstep: every link of ``links`` holds the LOCAL_POSITION_NED of the current tick."""
        boot_ms = round(self.vehicle_time_s() * 1000.0)
        _await_wall(
            f"LOCAL_POSITION_NED of vehicle time {boot_ms} ms",
            lambda: all(link.state().local_boot_ms >= boot_ms - 2 for link in links),
            interrupt,
        )

    def await_applied(
        self, pushed: list[tuple[int, np.ndarray]], interrupt: threading.Event
    ) -> None:
        """Lockstep: every vehicle ``i`` of ``pushed`` applied the setpoint just pushed to it."""
        t = self.vehicle_time_s()
        _await_wall(
            f"setpoints applied at vehicle time {t:.2f} s",
            lambda: all(self.setpoint_applied(i, t, p) for i, p in pushed),
            interrupt,
        )

    # --- the lockstep driver's view (``gcs.lockstep.World``) ------------------------------------
    @property
    def tick_s(self) -> float:
        """The emulator's scheduler tick (s): the step of its manual clock."""
        return float(self.emulator.config.tick_s)

    def io_settled(self, links: list[CountedLink]) -> bool:
        """Every byte between the ground station's ``links`` (link ``i`` talks to vehicle
        ``i``) and the emulator arrived and was handled: each link handled all its vehicle's
        endpoint sent, and the emulator read (and answered in the same pass) all each link
        sent. Read under the scheduler lock: a pass is either not begun or flushed."""
        with self.emulator.lock:
            for i, link in enumerate(links):
                c = self.emulator.vehicles[i].links[0].counters
                if c.tx_bytes != link.rx_bytes_handled or c.rx_bytes != link.tx_bytes_sent:
                    return False
        return True

    def serve_sent(self, links: list[CountedLink], wait_s: float) -> bool:
        """Read and answer, in the calling thread and at the current vehicle time, what
        ``links`` sent the emulator and it has not read yet (waiting up to ``wait_s`` wall
        seconds for bytes still on their way); whether it read any."""
        with self.emulator.lock:
            behind = any(
                self.emulator.vehicles[i].links[0].counters.rx_bytes != link.tx_bytes_sent
                for i, link in enumerate(links)
            )
        return behind and self.emulator.serve(wait_s)

    def drive_io(self, on: bool) -> None:
        """The lockstep driver reads and answers the emulator's links itself from now on
        (``on``; its advances and :meth:`serve_sent`), or hands them back to the emulator's
        scheduler thread."""
        self.emulator.hand_io_to_caller(on)

    def stop(self) -> None:
        """Stop the pacer and the emulator (idempotent on its side)."""
        if self.pacer is not None:
            self.pacer.stop()
        self.emulator.stop()


def _await_wall(what: str, predicate: Callable[[], bool], interrupt: threading.Event) -> None:
    """Lockstep: poll ``predicate`` (vehicle time is held, so the bound is wall time).

    Raises:
        MissionAborted: interrupted, or ``what`` not seen within ``LOCKSTEP_WAIT_S``.
    """
    import time

    from fcdapf_mav.gcs.errors import MissionAborted

    deadline = time.monotonic() + LOCKSTEP_WAIT_S
    while not predicate():
        if interrupt.is_set():
            raise MissionAborted("interrupted (Ctrl-C / SIGTERM)")
        if time.monotonic() > deadline:
            raise MissionAborted(f"lockstep: {what} not seen within {LOCKSTEP_WAIT_S:g} s")
        interrupt.wait(0.0002)


def traffic_specs(mission: Mission) -> tuple[TrafficSpec, ...]:
    """The scenario's moving obstacles as emulator ``TrafficSpec`` (ICAO
    ``ADSB_ICAO_BASE + j`` for obstacle ``j``, at flight altitude): what the built-in emulator
    and the simulated ADS-B receiver (``traffic_source``) publish."""
    from fcdapf_mav.emulator.traffic import TrafficSpec
    from fcdapf_mav.gcs.scenario_adapter import ADSB_ICAO_BASE

    sc = mission.scenario
    alt = float(sc.world.altitude_m)
    return tuple(
        TrafficSpec(
            icao=ADSB_ICAO_BASE + j,
            waypoints_ne_m=tuple((float(p[0]), float(p[1])) for p in ob.waypoints_ne_m),
            speed_m_s=float(ob.speed_m_s),
            down_m=-alt,
            start_time_s=float(ob.start_time_s),
            loop=bool(ob.loop),
        )
        for j, ob in enumerate(sc.world.moving.obstacles)
    )


def emulator_config(mission: Mission, speedup: float, **options: Any) -> EmulatorConfig:
    """The ``EmulatorConfig`` that flies ``mission`` (opens nothing)."""
    from fcdapf_mav.emulator.config import EmulatorConfig
    from fcdapf_mav.emulator.errors import EmulatorConfigError

    kwargs = emulator_fields(mission, speedup, **options)
    try:
        return EmulatorConfig(**kwargs)
    except (EmulatorConfigError, TypeError) as exc:
        raise EmulatorUnavailable(f"cannot configure the built-in emulator: {exc}") from exc


def emulator_fields(mission: Mission, speedup: float, **options: Any) -> dict[str, Any]:
    """The ``EmulatorConfig`` fields that fly ``mission``: the scenario's starts and moving
    obstacles, one shared frame at ``home``, ports the OS picks (opens nothing)."""
    try:
        from fcdapf_mav.emulator.config import PX4_SITL_HOME
        from fcdapf_mav.emulator.harness import free_udp_ports
    except ImportError as exc:  # pragma: no cover - the emulator ships with the package
        raise EmulatorUnavailable(
            f"the built-in emulator cannot be imported ({exc}); give every "
            "vehicle a connection to fly external vehicles"
        ) from exc
    sc = mission.scenario
    n = sc.n
    home = PX4_SITL_HOME if mission.home is None else mission.home
    traffic = traffic_specs(mission)
    kwargs: dict[str, Any] = {
        "n_vehicles": n,
        "autopilot": mission.emulator_autopilot,
        "speedup": speedup,
        "home": home,
        "starts_ned_m": tuple((float(p[0]), float(p[1]), 0.0) for p in sc.starts_ne_m),
        "local_origin": "home",
        "traffic": traffic,
        "traffic_epoch_s": TRAFFIC_WAIT_EPOCH_S,
    }
    if mission.emulator_streams == "mission":
        kwargs["rates_hz"] = dict(mission.rates.telemetry_hz)
    keys = {k.key for k in (mission.signing_of(i) for i in range(n)) if k is not None}
    if len(keys) > 1:
        raise EmulatorUnavailable(
            "the built-in emulator takes one signing key for all its vehicles; the mission "
            "gives several (per-vehicle signing needs external vehicles)"
        )
    if keys:
        kwargs["signing_key"] = keys.pop()
    if mission.emulator_autopilot == "px4":
        # PX4 SITL's offboard link: the vehicle sends to a UDP port the ground station binds
        ports = options.get("remote_ports") or tuple(free_udp_ports(n))
        kwargs.update(remote_ports=tuple(ports), local_port_base=0)
    else:
        # ArduPilot SITL's SERIAL0: a TCP server per instance, on a port the OS picks
        kwargs.update(base_port=0, udp_out_base=None)
    kwargs.update(options)
    return kwargs


def start(
    mission: Mission, speedup: float, lockstep: bool = False, paced: bool = True, **options: Any
) -> EmulatorHandle:
    """Start the in-process emulator for ``mission``; returns its handle.

    ``options`` are extra ``EmulatorConfig`` fields (e.g. ``refuse_arm=(2,)`` in tests).
    ``lockstep`` with ``paced=False``: the manual clock stands still until the caller's
    driver (``gcs.lockstep.Lockstep``) advances it; no pacer.
    """
    from fcdapf_mav.emulator import Emulator
    from fcdapf_mav.emulator.harness import held_udp_ports

    if lockstep:
        options = {**options, "clock": "manual"}
    with held_udp_ports(ports_to_hold(mission, options)) as ports:
        if ports:
            options = {**options, "remote_ports": ports}
        cfg = emulator_config(mission, speedup, **options)
        emu = Emulator(cfg)
        emu.start()
    pacer = None
    if lockstep and paced:
        pacer = Pacer(emu, speedup)
        pacer.start()
    connections = emu.connection_strings()
    logger.info(
        "built-in emulator: %d %s vehicles at %gx: %s",
        cfg.n_vehicles,
        cfg.autopilot,
        cfg.speedup,
        ", ".join(connections),
    )
    return EmulatorHandle(
        emulator=emu,
        connections=connections,
        sysids=[i + 1 for i in range(cfg.n_vehicles)],
        clock=SourceClock(lambda: float(emu.time_s), speedup),
        home=mission.home or cfg.home,
        pacer=pacer,
    )


def ports_to_hold(mission: Mission, options: dict[str, Any]) -> int:
    """How many ground-station ports to hold while the emulator binds its own: one per PX4
    vehicle, unless the caller chose them."""
    if mission.emulator_autopilot != "px4" or "remote_ports" in options:
        return 0
    return mission.scenario.n


def mavsdk_connection(handle: EmulatorHandle, i: int) -> str:
    """The MAVSDK URL of vehicle ``i``'s endpoint."""
    return str(handle.emulator.mavsdk_urls()[i])

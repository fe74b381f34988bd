"""Fly a mission: the ground station's one loop that owns (vehicle) time.

Phases, every wait in vehicle time:

1. **connect** - one link per vehicle (the built-in emulator's endpoints when the mission names no
   connection), GCS heartbeat at 1 Hz, first vehicle heartbeat, telemetry rates;
2. **prepare** (each vehicle in its own worker thread, so a slow one delays no other): wait until
   armable, align its local frame to the map, arm, take off to the flight altitude, stream a hold
   setpoint, OFFBOARD / GUIDED verified from the heartbeat;
3. **plan** - telemetry -> planner -> setpoints for every vehicle at ``plan_hz``; the links stream
   the latest setpoint at ``setpoint_hz`` on their own threads, so planning never stalls them;
   stops when every vehicle is within the tolerance of its slot (then holds for ``hold_s``), on
   ``formation_s``, on a failure or on an interrupt;
4. **end** - land and disarm (or hold) every vehicle; on any failure or interrupt the failsafe
   choice (land or hold) is applied to every vehicle that is still reachable;
5. **record** - flush the ``.tlog``, export CSV, summary and plot into the run folder.
"""

from __future__ import annotations

import logging
import math
import sys
import threading
import time
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from fcdapf_mav.gcs import scenario_adapter
from fcdapf_mav.gcs.clock import Clock, ScaledClock, TelemetryClock, wait_until
from fcdapf_mav.gcs.errors import CommandRefused, GcsError, MissionAborted
from fcdapf_mav.gcs.links.base import Setpoint, VehicleLink, make_link
from fcdapf_mav.gcs.mission import Mission
from fcdapf_mav.gcs.status import StatusBoard, VehicleRow
from fcdapf_mav.gcs.telemetry import LANDED_ON_GROUND
from fcdapf_mav.gcs.traffic import TrafficTracker, merge_reports
from fcdapf_mav.logs.context import PLANNING_END_TEXT, PLANNING_START_TEXT
from fcdapf_mav.logs.export import TLOG_NAME, ExportResult, write_outputs
from fcdapf_mav.logs.frames import estimate_local_origin
from fcdapf_mav.logs.tlog import TlogWriter, read_tlog
from fcdapf_mav.logs.tracks import FRAME_ALIGN_SNAP_M, extract

logger = logging.getLogger(__name__)

MIN_SWITCH_INTERVAL_S = 0.0002
"""Shortest thread switch interval the runner sets under a speedup (s)."""
FRESH_HEARTBEAT_S = 1.5
"""Failsafe: vehicle seconds to wait for a heartbeat newer than the state it acts on."""
ON_GROUND_M = 0.3
"""Failsafe: below this height (m) an armed vehicle is disarmed rather than landed."""
LOCKSTEP_TICK_S = 0.01
"""The emulator's scheduler tick (``EmulatorConfig.tick_s`` default): telemetry period in
lockstep."""
LOCKSTEP_WAIT_S = 10.0
"""Lockstep: wall seconds to wait for a tick's telemetry or a setpoint's application."""


@dataclass
class RunResult:
    """Outcome of :func:`run_mission`."""

    ok: bool
    run_dir: Path
    reason: str = ""
    error: BaseException | None = None
    time_to_formation_s: float | None = None
    min_separation_m: float = math.inf
    export: ExportResult | None = None
    setpoint_times_s: dict[str, list[float]] = field(default_factory=dict)
    """Vehicle time (s) of every setpoint sent, per vehicle (with ``record_setpoint_times``)."""
    setpoint_wall_s: dict[str, list[float]] = field(default_factory=dict)
    """Wall time (s, monotonic) of the same setpoints."""
    plan_ticks: int = 0
    """Planning-loop iterations."""
    plan_wall_s: list[float] = field(default_factory=list)
    """Wall time (s) spent in each planner call (with ``record_setpoint_times``)."""
    planning_vehicle_s: tuple[float, float] | None = None
    """(start, end) of the planning phase on the run's vehicle clock (s)."""
    wall_s: float = 0.0


def new_run_dir(base: Path) -> Path:
    """``base/<YYYYmmdd-HHMMSS>[-k]``, created, unique."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base.mkdir(parents=True, exist_ok=True)
    for k in range(1000):
        d = base / (stamp if k == 0 else f"{stamp}-{k}")
        try:
            d.mkdir()
            return d
        except FileExistsError:
            continue
    raise GcsError(f"cannot create a run folder under {base}")


class Runner:
    """One mission run. Construct, then :meth:`run`; :meth:`interrupt` from a signal handler."""

    def __init__(
        self,
        mission: Mission,
        speedup: float = 1.0,
        run_dir: Path | None = None,
        status: StatusBoard | None = None,
        emulator_options: dict[str, Any] | None = None,
        record_setpoint_times: bool = False,
        lockstep: bool = False,
    ) -> None:
        if lockstep and not mission.uses_emulator:
            raise GcsError("lockstep needs the built-in emulator (no vehicle connections)")
        self.mission = mission
        self.speedup = speedup
        self.lockstep = lockstep
        self.run_dir = run_dir
        self.status = status or StatusBoard(quiet=True)
        self.emulator_options = emulator_options or {}
        self.record_setpoint_times = record_setpoint_times
        self.links: list[VehicleLink] = []
        self.clock: Clock = ScaledClock(speedup)
        self.emulator: Any = None
        self.tlog: TlogWriter | None = None
        self._interrupt = threading.Event()
        self.phase = "init"
        self.min_separation_m = math.inf
        self.time_to_formation_s: float | None = None
        self.plan_ticks = 0
        self.plan_wall_s: list[float] = []
        self.planning_vehicle_s: tuple[float, float] | None = None
        self.tracker: TrafficTracker | None = None

    def interrupt(self) -> None:
        """Ask for an orderly stop (Ctrl-C / SIGTERM): every vehicle holds, then lands."""
        self._interrupt.set()
        for link in self.links:
            stop = getattr(link, "interrupt", None)
            if stop is not None:
                stop()

    # ------------------------------------------------------------------ main
    def run(self) -> RunResult:
        """Fly the mission; never raises for vehicle trouble (see ``RunResult.error``).

        Under a speedup the interpreter's thread switch interval is shortened for the run (and
        restored after it): the default 5 ms a busy thread may keep the GIL would be
        ``5 x speedup`` ms of vehicle time for a link thread waiting to send a setpoint.
        """
        old_switch = sys.getswitchinterval()
        if self.speedup > 1.0:
            sys.setswitchinterval(max(MIN_SWITCH_INTERVAL_S, old_switch / self.speedup))
        try:
            return self._run()
        finally:
            sys.setswitchinterval(old_switch)

    def _run(self) -> RunResult:
        wall0 = time.monotonic()
        m = self.mission
        self.run_dir = self.run_dir or new_run_dir(m.log_dir)
        result = RunResult(ok=False, run_dir=self.run_dir)
        planner = scenario_adapter.make_planner(m)
        guard = scenario_adapter.make_guard(m)
        try:
            self._open(guard)
            self._connect()
            self._prepare(planner)
            self._plan(planner)
            self._finish(m.at_end)
            result.ok = True
        except BaseException as exc:
            result.error = exc
            result.reason = str(exc) or type(exc).__name__
            if isinstance(exc, KeyboardInterrupt):
                result.reason = "interrupted"
            logger.error("run stopped: %s", result.reason)
            self.status.event(f"STOP: {result.reason}; applying failsafe")
            self._failsafe(m.failsafe.interrupt if self._interrupt.is_set() else m.failsafe.refusal)
        finally:
            for link in self.links:
                if hasattr(link, "setpoint_times_s"):
                    result.setpoint_times_s[link.config.name] = list(link.setpoint_times_s)
                if hasattr(link, "setpoint_wall_s"):
                    result.setpoint_wall_s[link.config.name] = list(link.setpoint_wall_s)
            self._close()
            result.time_to_formation_s = self.time_to_formation_s
            result.min_separation_m = self.min_separation_m
            result.plan_ticks = self.plan_ticks
            result.plan_wall_s = list(self.plan_wall_s)
            result.planning_vehicle_s = self.planning_vehicle_s
            try:
                result.export = self.export()
            except Exception as exc:  # an export problem must not hide the flight's outcome
                logger.exception("export failed")
                if result.ok:
                    result.ok, result.reason, result.error = False, f"export failed: {exc}", exc
            result.wall_s = time.monotonic() - wall0
        return result

    def export(self) -> ExportResult:
        """Rebuild CSV, summary and plot from this run's ``.tlog``."""
        assert self.run_dir is not None
        ctx = self.mission.export_context()
        rec = extract(read_tlog(self.run_dir / TLOG_NAME), ctx)
        return write_outputs(rec, ctx, self.run_dir, source=TLOG_NAME)

    # ------------------------------------------------------------------ phases
    def _open(self, guard: Any) -> None:
        m = self.mission
        self.phase = "connect"
        assert self.run_dir is not None
        conns: list[tuple[str, int | None]]
        if m.uses_emulator:
            from fcdapf_mav.gcs import emulator_adapter

            self.emulator = emulator_adapter.start(
                m, self.speedup, lockstep=self.lockstep, **self.emulator_options
            )
            conns = list(zip(self.emulator.connections, self.emulator.sysids, strict=True))
            self.clock = self.emulator.clock
        else:
            conns = [(v.connection.pymavlink, v.sysid) for v in m.vehicles]  # type: ignore[union-attr]
            self.clock = TelemetryClock(self.speedup)
        self.tlog = TlogWriter(self.run_dir / TLOG_NAME).open()
        for i, (conn, sysid) in enumerate(conns):
            backend = m.vehicles[i].link
            if backend == "mavsdk" and m.uses_emulator:
                from fcdapf_mav.gcs import emulator_adapter

                conn = emulator_adapter.mavsdk_connection(self.emulator, i)
            cfg = m.link_config(i, conn, sysid)
            if self.lockstep:
                # a position at every emulator tick: each planning instant has its own sample
                rates = {**cfg.telemetry_hz, "LOCAL_POSITION_NED": 1.0 / LOCKSTEP_TICK_S}
                cfg = replace(cfg, telemetry_hz=rates)
            link = make_link(backend, cfg, self.clock, self.tlog, guard)
            if self.record_setpoint_times and hasattr(link, "record_setpoint_times"):
                link.record_setpoint_times = True
            self.links.append(link)
        for link in self.links:
            link.start()
        self.status.event(
            f"connecting to {len(self.links)} vehicles "
            f"({'built-in emulator' if m.uses_emulator else 'external'})"
        )

    def _parallel(self, what: str, fn: Any) -> None:
        """Run ``fn(i, link)`` for every vehicle in its own thread; raise the first failure.

        The first failure interrupts the other vehicles' sequences (their waits return at once),
        so the failsafe starts without waiting for them to finish, e.g., a takeoff.
        """
        errors: list[BaseException] = []
        with ThreadPoolExecutor(max_workers=len(self.links), thread_name_prefix=what) as pool:
            futs = {pool.submit(fn, i, link): i for i, link in enumerate(self.links)}
            done, pending = wait(futs, return_when=FIRST_EXCEPTION)
            for f in pending:
                stop = getattr(self.links[futs[f]], "interrupt", None)
                if stop is not None:
                    stop()
            failed = sorted((f for f in done if f.exception() is not None), key=futs.__getitem__)
            # the root causes first, then what the interrupt made the others raise
            for f in [*failed, *sorted(pending, key=futs.__getitem__)]:
                exc = f.exception()  # waits for a pending one to finish
                if exc is not None:
                    errors.append(exc)
        if self._interrupt.is_set():
            raise MissionAborted("interrupted (Ctrl-C / SIGTERM)")
        if errors:
            first = errors[0]
            if len(errors) > 1:
                logger.error("also: %s", "; ".join(str(e) for e in errors[1:]))
            raise first

    def _connect(self) -> None:
        to = self.mission.timeouts

        def one(i: int, link: VehicleLink) -> None:
            s = link.wait_heartbeat(to.heartbeat_s)
            self.status.event(
                f"{link.config.name}: heartbeat from system {s.sysid} "
                f"({s.mode}); requesting telemetry"
            )
            link.request_telemetry()

        self._parallel("connect", one)

    def _align(self, i: int, link: VehicleLink) -> None:
        """Set the link's map offset from GLOBAL/LOCAL position when the mission has a home."""
        home = self.mission.home
        if home is None or self.mission.uses_emulator:
            return
        s = link.state()
        if not (math.isfinite(s.lat_deg) and s.has_position):
            return
        off = estimate_local_origin(
            home,
            np.array([s.lat_deg]),
            np.array([s.lon_deg]),
            (s.pos_ned_m[:2] - np.array(link.frame_offset_ne_m))[None],
        )
        if np.all(np.abs(off) < FRAME_ALIGN_SNAP_M):
            off = np.zeros(2)
        link.frame_offset_ne_m = (float(off[0]), float(off[1]))
        logger.info("%s: local origin at N%.2f E%.2f m of the map", link.config.name, *off)

    def _prepare(self, planner: Any) -> None:
        self.phase = "prepare"
        to = self.mission.timeouts
        alt = planner.altitude_m

        def one(i: int, link: VehicleLink) -> None:
            name = link.config.name
            link.wait_armable(to.armable_s)
            self._align(i, link)
            self.status.event(f"{name}: armable; arming")
            link.arm()
            self.status.event(f"{name}: armed; taking off to {alt:g} m")
            link.takeoff(alt, to.takeoff_s)
            p = link.state().pos_ned_m.copy()
            p[2] = -alt
            link.start_offboard(p, to.mode_s)
            self.status.event(f"{name}: {link.state().mode}, holding at N{p[0]:.1f} E{p[1]:.1f}")

        self._parallel("prepare", one)

    def _states(self) -> list[Any]:
        return [link.state() for link in self.links]

    def _check_fleet(self, states: list[Any], offboard_modes: set[str]) -> None:
        for s in states:
            if s.heartbeats and not s.link_ok:
                raise MissionAborted(
                    f"link lost (no heartbeat for > {self.mission.timeouts.link_loss_s:g} s)",
                    s.name,
                )
            if s.mode not in offboard_modes:
                raise MissionAborted(
                    f"left the offboard mode: now {s.mode} (vehicle failsafe?)", s.name
                )

    def _plan(self, planner: Any) -> None:
        self.phase = "plan"
        offboard_modes = {
            link.dialect.offboard.name
            for link in self.links
            if getattr(link, "dialect", None) is not None
        } or {"OFFBOARD"}
        home = self.mission.home or getattr(self.emulator, "home", None)
        self.tracker = TrafficTracker(home) if home is not None else None
        if self.lockstep:
            self.emulator.take_time()
        for link in self.links:
            link.send_text(PLANNING_START_TEXT)
        t0 = self.clock.now_s()
        if self.emulator is not None:
            # the scenario's t = 0: moving obstacles leave their first waypoint now
            self.emulator.start_world()
        self.planning_vehicle_s = (t0, t0)
        try:
            self._plan_loop(planner, t0, offboard_modes)
        finally:
            if self.lockstep:
                self.emulator.release_time()
            for link in self.links:
                link.send_text(PLANNING_END_TEXT)

    def _plan_loop(self, planner: Any, t0: float, offboard_modes: set[str]) -> None:
        m = self.mission
        period = 1.0 / m.rates.plan_hz
        next_t = t0
        reached_at: float | None = None
        window_start: float | None = None
        slots = planner.slots_ne_m
        alt = planner.altitude_m
        record = self.record_setpoint_times
        while True:
            if self._interrupt.is_set():
                raise MissionAborted("interrupted (Ctrl-C / SIGTERM)")
            now = self.clock.now_s()
            if now < next_t - 1e-9:
                if self.lockstep:
                    self.emulator.advance(next_t - now)
                else:
                    # nothing to wait on but time: the interrupt event is the only early wake-up
                    wait_until(self.clock, self._interrupt.is_set, next_t - now)
                continue
            next_t = max(next_t + period, now)
            if self.lockstep:
                self._await_telemetry()
            states = self._states()
            self._check_fleet(states, offboard_modes)
            pos = np.array([s.pos_ned_m for s in states])
            vel = np.array([s.vel_ned_m_s for s in states])
            self._track_separation(pos)
            traffic = self._traffic(now)
            w0 = time.perf_counter()
            sp, vff, yaw = planner.step(now - t0, pos[:, :2], vel[:, :2], traffic)
            self.plan_ticks += 1
            if record:
                self.plan_wall_s.append(time.perf_counter() - w0)
            self.planning_vehicle_s = (t0, now)
            pushed: list[tuple[int, np.ndarray]] = []
            for i, link in enumerate(self.links):
                target = np.array([sp[i, 0], sp[i, 1], -alt])
                why = link.set_setpoint(
                    Setpoint(target, np.array([vff[i, 0], vff[i, 1], 0.0]), float(yaw[i]))
                )
                if why:
                    logger.warning(
                        "%s: planner setpoint refused at the link edge: %s", link.config.name, why
                    )
                else:
                    pushed.append((i, target))
            if self.lockstep:
                self._await_applied(pushed)
            dist = np.hypot(pos[:, 0] - slots[:, 0], pos[:, 1] - slots[:, 1])
            inside = int((dist <= m.tolerance_m).sum())
            self.status.update(
                self.phase,
                now - t0,
                [VehicleRow(s, float(d)) for s, d in zip(states, dist, strict=True)],
                inside,
            )
            speed = np.hypot(vel[:, 0], vel[:, 1])
            settled = inside == len(self.links) and bool(np.all(speed < m.settle_speed_m_s))
            # the offline simulator's criterion: in tolerance and settled, for dwell_s
            if not settled:
                window_start = None
            elif window_start is None:
                window_start = now
            if (
                reached_at is None
                and window_start is not None
                and (now - window_start >= m.dwell_s)
            ):
                reached_at = now
                self.time_to_formation_s = window_start - t0
                self.status.event(
                    f"formation reached after {window_start - t0:.1f} s; holding {m.hold_s:g} s"
                )
                self.phase = "hold formation"
            if reached_at is not None and now - reached_at >= m.hold_s:
                break
            if now - t0 > m.timeouts.formation_s:
                raise MissionAborted(
                    f"formation not reached within {m.timeouts.formation_s:g} s; in formation "
                    f"{inside}/{len(self.links)}, distances {np.round(dist, 1).tolist()} m"
                )

    def _await_wall(self, what: str, predicate: Any) -> None:
        """Lockstep: poll ``predicate`` (vehicle time is frozen, so the bound is wall time)."""
        deadline = time.monotonic() + LOCKSTEP_WAIT_S
        pause = threading.Event()
        while not predicate():
            if self._interrupt.is_set():
                raise MissionAborted("interrupted (Ctrl-C / SIGTERM)")
            if time.monotonic() > deadline:
                raise MissionAborted(f"lockstep: {what} not seen within {LOCKSTEP_WAIT_S:g} s")
            pause.wait(0.0002)

    def _await_telemetry(self) -> None:
        """Lockstep: every link holds the LOCAL_POSITION_NED of the emulator's current tick."""
        boot_ms = round(self.emulator.vehicle_time_s() * 1000.0)
        self._await_wall(
            f"LOCAL_POSITION_NED of vehicle time {boot_ms} ms",
            lambda: all(link.state().local_boot_ms >= boot_ms - 2 for link in self.links),
        )

    def _await_applied(self, pushed: list[tuple[int, np.ndarray]]) -> None:
        """Lockstep: every vehicle applied the setpoint just pushed to it."""
        t = self.emulator.vehicle_time_s()
        self._await_wall(
            f"setpoints applied at vehicle time {t:.2f} s",
            lambda: all(self.emulator.setpoint_applied(i, t, p) for i, p in pushed),
        )

    def _traffic(self, now_s: float) -> dict[int, np.ndarray]:
        """Moving obstacles heard as ADSB_VEHICLE on any link: ICAO -> map NED position (3,)
        (m) at ``now_s``, dead-reckoned between reports (``traffic.TrafficTracker``)."""
        if self.tracker is None:
            return {}
        self.tracker.update(merge_reports([link.traffic() for link in self.links]))
        return self.tracker.positions(now_s)

    def _track_separation(self, pos: np.ndarray) -> None:
        n = pos.shape[0]
        if n < 2 or not np.all(np.isfinite(pos)):
            return
        d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
        d[np.arange(n), np.arange(n)] = np.inf
        self.min_separation_m = min(self.min_separation_m, float(d.min()))

    def _finish(self, how: str) -> None:
        self.phase = "land" if how == "land" else "hold"
        to = self.mission.timeouts

        def one(i: int, link: VehicleLink) -> None:
            if how == "hold":
                link.hold()
            else:
                link.land(to.land_s)
            done = "landed and disarmed" if how == "land" else "holding"
            self.status.event(f"{link.config.name}: {done}")

        self._parallel(self.phase, one)

    def _failsafe(self, how: str) -> None:
        """Make every reachable vehicle safe; collect but do not raise errors."""
        self._interrupt.clear()
        for link in self.links:
            clear = getattr(link, "clear_interrupt", None)
            if clear is not None:
                clear()
        to = self.mission.timeouts

        def one(i: int, link: VehicleLink) -> None:
            s = link.state()
            name = link.config.name
            if not s.heartbeats or not s.link_ok:
                return
            # an arm or mode command just accepted may not show yet: wait for a fresh heartbeat
            n = s.heartbeats
            wait_until(self.clock, lambda: link.state().heartbeats > n, FRESH_HEARTBEAT_S)
            s = link.state()
            try:
                if not s.armed:
                    return
                on_ground = s.landed_state == LANDED_ON_GROUND or (
                    s.has_position and -float(s.pos_ned_m[2]) < ON_GROUND_M
                )
                disarm = getattr(link, "disarm", None)
                if on_ground and disarm is not None:
                    try:
                        disarm()
                        self.status.event(f"{name}: disarmed on the ground (failsafe)")
                        return
                    except CommandRefused:  # already lifting off: land it instead
                        logger.info("%s: disarm refused near the ground; landing", name)
                if how == "hold" and not on_ground:
                    link.hold()
                    self.status.event(f"{name}: holding (failsafe)")
                    return
                link.land(to.land_s)
                self.status.event(f"{name}: landed (failsafe)")
            except GcsError as exc:
                logger.error("%s: failsafe %s failed: %s", name, how, exc)

        with ThreadPoolExecutor(max_workers=max(len(self.links), 1)) as pool:
            list(pool.map(lambda a: one(*a), enumerate(self.links)))

    def _close(self) -> None:
        for link in self.links:
            try:
                link.stop()
            except Exception:
                logger.exception("%s: stopping the link", link.config.name)
        if self.emulator is not None:
            try:
                self.emulator.stop()
            except Exception:
                logger.exception("stopping the emulator")
        if self.tlog is not None:
            self.tlog.close()


def run_mission(mission: Mission, **kwargs: Any) -> RunResult:
    """Convenience: ``Runner(mission, **kwargs).run()``."""
    return Runner(mission, **kwargs).run()

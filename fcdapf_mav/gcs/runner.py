"""Fly a mission: the ground station's one loop that owns (vehicle) time.

Phases, every wait in vehicle time:

1. **connect** - one link per vehicle (the built-in emulator's endpoints when the mission names no
   connection), GCS heartbeat at 1 Hz, first vehicle heartbeat, telemetry rates;
2. **prepare** (each vehicle in its own worker thread, so a slow one delays no other): wait until
   armable, align its local frame to the map, arm, take off to the flight altitude, stream a hold
   setpoint, OFFBOARD / GUIDED verified from the heartbeat;
3. **plan** - telemetry -> planner -> setpoints for every vehicle at ``plan_hz``; the links stream
   the latest setpoint at ``setpoint_hz`` on their own threads, so planning never stalls them;
   each tick checks every vehicle (:mod:`.watch`: link lost, disarmed, out of OFFBOARD/GUIDED,
   landed, beyond the map) and applies the mission's per-vehicle policy (land all, hold all, or
   continue without it); stops when every vehicle still flying is within the tolerance of its
   slot (then holds for ``hold_s``), on ``formation_s``, on a failure or on an interrupt;
4. **end** - land and disarm (or hold) every vehicle; on any failure or interrupt the failsafe
   choice (land or hold) is applied to every vehicle, whatever its link did (:mod:`.failsafe`);
5. **record** - flush the ``.tlog``, export CSV, summary and plot into the run folder
   (``export=False``: the ``.tlog`` alone).

Every way out is bounded in wall time (docs/ground-station.md, "How a run ends"): each wait has a
vehicle-time timeout and a wall-clock backstop, and no clock can freeze (:mod:`.clock`).

Why this module is over 450 lines: it is the one sequence of those phases over one shared state
(links, clock, the vehicles still in the formation, faults), read top to bottom as the run goes.
Everything with an idea of its own lives beside it: the per-vehicle threads (:mod:`.fanout`),
the clocks (:mod:`.clock`, :mod:`.lockstep`), the fault checks (:mod:`.watch`), the failsafe
(:mod:`.failsafe`), arming and map alignment (:mod:`.arming`, :mod:`.alignment`), the interpreter
tuning (:mod:`.interpreter`) and the result (:mod:`.run_result`).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from fcdapf_mav.formation_detector import FormationCriterion, FormationDetector, FormationStatus
from fcdapf_mav.gcs import emulator_adapter, emulator_process, scenario_adapter
from fcdapf_mav.gcs.alignment import align_to_map
from fcdapf_mav.gcs.arming import arm_when_ready
from fcdapf_mav.gcs.clock import Clock, FleetClock, ScaledClock, wait_until
from fcdapf_mav.gcs.emulator_adapter import EmulatorHandle
from fcdapf_mav.gcs.emulator_process import EmulatorProcess
from fcdapf_mav.gcs.errors import FormationTimeout, GcsError, MissionAborted
from fcdapf_mav.gcs.failsafe import make_all_safe, make_safe
from fcdapf_mav.gcs.fanout import for_each_vehicle
from fcdapf_mav.gcs.interpreter import tuned_for_flight
from fcdapf_mav.gcs.links.base import Setpoint, VehicleLink, make_link
from fcdapf_mav.gcs.links.hub import burst
from fcdapf_mav.gcs.links.wire import PortInUse
from fcdapf_mav.gcs.lockstep import CommandLink, Lockstep, WallPace, align_positions
from fcdapf_mav.gcs.mission import Mission
from fcdapf_mav.gcs.run_result import FlightSpan, RunResult, new_run_dir
from fcdapf_mav.gcs.scenario_adapter import GcsPlanner
from fcdapf_mav.gcs.status import StatusBoard, VehicleRow
from fcdapf_mav.gcs.traffic import TrafficTracker, merge_reports
from fcdapf_mav.gcs.traffic_link import TrafficLink
from fcdapf_mav.gcs.watch import LINK_LOSS, Fault, active_distances, fault_of
from fcdapf_mav.logs.context import PLANNING_END_TEXT, PLANNING_START_TEXT
from fcdapf_mav.logs.export import TLOG_NAME, ExportResult, write_outputs
from fcdapf_mav.logs.tlog import TlogWriter, read_tlog
from fcdapf_mav.logs.tracks import extract
from fcdapf_mav.planner import kernels

logger = logging.getLogger(__name__)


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
        paced_lockstep: bool = False,
        pace: bool = False,
        export: bool = True,
        emulator_process: bool = False,
    ) -> None:
        if lockstep and not mission.uses_emulator:
            raise GcsError("lockstep needs the built-in emulator (no vehicle connections)")
        if emulator_process and (
            lockstep
            or not mission.uses_emulator
            or any(v.link != "pymavlink" for v in mission.vehicles)
        ):
            raise GcsError(
                "the emulator in a process of its own runs on its own clock: it needs the "
                "built-in emulator (no vehicle connections), pymavlink links and no lockstep"
            )
        self.mission = mission
        self.speedup = speedup
        self.lockstep = lockstep
        self.paced_lockstep = paced_lockstep or any(v.link != "pymavlink" for v in mission.vehicles)
        """Lockstep the old way: a pacer at ``speedup`` outside planning, the runner stepping
        the emulator while planning. MAVSDK links (whose own threads and wall-clock timers no
        lockstep driver can wait for) and ``paced_lockstep=True`` (a benchmark's baseline) fly
        this way; pymavlink links otherwise run on the event-driven :class:`Lockstep` driver."""
        self.pace = pace
        self.emulator_process = emulator_process
        """The built-in emulator in a child process on its own wall clock
        (:mod:`.emulator_process`); the links read its time as external vehicles' time."""
        """Event-driven lockstep: vehicle time never ahead of ``speedup`` x wall time (what
        ``fcdapf-gcs --speedup K`` flies); False: as fast as the work (``--speedup max``)."""
        self.export_outputs = export
        """Rebuild CSV, summary and plot from the ``.tlog`` after the flight; False: the
        ``.tlog`` only (a sweep reads its numbers from the ``.tlog`` and keeps no plot)."""
        self.driver: Lockstep | None = None
        self.span = FlightSpan()
        self.run_dir = run_dir
        self.status = status or StatusBoard(quiet=True)
        self.emulator_options = emulator_options or {}
        self.record_setpoint_times = record_setpoint_times
        self.links: list[VehicleLink] = []
        self.clock: Clock = ScaledClock(speedup)
        self.emulator: EmulatorHandle | EmulatorProcess | None = None
        self.tlog: TlogWriter | None = None
        self._interrupt = threading.Event()
        self.phase = "init"
        self.min_separation_m = math.inf
        self.formation: FormationStatus | None = None
        """The formation detector's latest status while planning."""
        self.plan_ticks = 0
        self.plan_wall_s: list[float] = []
        self.planning_vehicle_s: tuple[float, float] | None = None
        self.tracker: TrafficTracker | None = None
        self.faults: list[Fault] = []
        self.active: np.ndarray = np.ones(len(mission.vehicles), dtype=bool)
        """Vehicles still flying the formation."""
        self._hurry = threading.Event()
        self.interrupts = 0
        self._dropouts: list[threading.Thread] = []
        self.traffic_link: TrafficLink | None = None
        self._failsafe_report: list[str] = []

    @property
    def driven(self) -> bool:
        """Lockstep on the event-driven driver (pymavlink links, no traffic link)."""
        return self.lockstep and not self.paced_lockstep and self.mission.traffic is None

    def interrupt(self) -> None:
        """Ask for an orderly stop (Ctrl-C / SIGTERM): every vehicle holds, then lands.

        A second call (Ctrl-C again) stops waiting: each vehicle gets one more land command and
        the run ends at once, files written.
        """
        self.interrupts += 1
        if self.interrupts > 1:
            self._hurry.set()
        self._interrupt.set()
        for link in self.links:
            stop = getattr(link, "interrupt", None)
            if stop is not None:
                stop()
        if self.driver is not None:
            self.driver.poke()

    # ------------------------------------------------------------------ main
    def run(self) -> RunResult:
        """Fly the mission; never raises for vehicle trouble (see ``RunResult.error``).

        Unless the event-driven lockstep owns time (no deadline to meet, so nothing to pay for),
        the interpreter is tuned for the flight (:mod:`.interpreter`: thread switch interval
        under a speedup, no full garbage collection walking the whole heap) and restored after.
        """
        with contextlib.nullcontext() if self.driven else tuned_for_flight(self.speedup):
            return self._run()

    def _run(self) -> RunResult:
        wall0 = time.monotonic()
        m = self.mission
        self.run_dir = self.run_dir or new_run_dir(m.log_dir)
        result = RunResult(ok=False, run_dir=self.run_dir)
        # before any vehicle arms: compiling in flight would stop the setpoints for seconds
        compile_s = kernels.compile_for_flight()
        if compile_s > 1.0:
            self.status.event(
                f"planner compiled in {compile_s:.1f} s (once per install; cached from now on)"
            )
        planner = scenario_adapter.make_planner(m)
        guard = scenario_adapter.make_guard(m)
        self.guard = guard
        try:
            self._open(guard)
            self.span.begin(self.clock.now_s())
            self._connect()
            self._prepare(planner)
            self._plan(planner)
            self._finish(m.at_end)
            self._join_dropouts()
            result.ok = not self.faults
            if self.faults:
                result.reason = "formation flown without " + "; ".join(map(str, self.faults))
        except BaseException as exc:
            result.error = exc
            result.reason = str(exc) or type(exc).__name__
            if isinstance(exc, KeyboardInterrupt):
                result.reason = "interrupted"
            result.invalid = isinstance(exc, PortInUse)
            logger.error("run stopped: %s", result.reason)
            if self.links:
                self.status.event(f"STOP: {result.reason}; applying failsafe")
                self._failsafe(self._failsafe_choice(exc))
        finally:
            result.faults = list(self.faults)
            result.failsafe = list(self._failsafe_report)
            for link in self.links:
                if hasattr(link, "setpoint_times_s"):
                    result.setpoint_times_s[link.config.name] = list(link.setpoint_times_s)
                if hasattr(link, "setpoint_wall_s"):
                    result.setpoint_wall_s[link.config.name] = list(link.setpoint_wall_s)
            self._close()
            if self.formation is not None:
                result.first_formed_s = self.formation.first_formed_s
                result.held_fraction = self.formation.held_fraction
            result.min_separation_m = self.min_separation_m
            result.plan_ticks = self.plan_ticks
            result.plan_wall_s = list(self.plan_wall_s)
            result.planning_vehicle_s = self.planning_vehicle_s
            result.span = self.span
            try:
                result.export = self.export() if self.export_outputs else None
            except Exception as exc:  # an export problem must not hide the flight's outcome
                if result.ok:
                    logger.exception("export failed")
                    result.ok, result.reason, result.error = False, f"export failed: {exc}", exc
                else:  # e.g. stopped before any vehicle was heard: nothing to export, no trace
                    debug = logger.isEnabledFor(logging.DEBUG)
                    logger.warning("no export of this run: %s", exc, exc_info=debug)
            result.wall_s = time.monotonic() - wall0
        return result

    def run_info(self) -> dict[str, Any]:
        """The summary's ``run`` section: how the run's time went (the .tlog has vehicle time
        only, so an export from the .tlog alone has no such section)."""
        asked: float | str = self.speedup
        if not self.mission.uses_emulator:
            clock, asked = "the vehicles' own (time_boot_ms)", "n/a"
        elif self.emulator_process:
            clock = "wall: the emulator runs on its own, in a process of its own"
        elif not self.lockstep:
            clock = "wall: the emulator runs on its own"
        elif self.driver is None:
            clock = "lockstep (MAVSDK or traffic links): paced outside planning, " + (
                "planning waits for the ground station"
                if self.pace
                else "planning as fast as the work"
            )
        elif self.pace:
            clock = "lockstep: vehicle time waits for the ground station"
        else:
            clock, asked = "lockstep, as fast as the work", "max"
        return {"clock": clock, "speedup_asked": asked, **self.span.as_dict()}

    def export(self) -> ExportResult:
        """Rebuild CSV, summary and plot from this run's ``.tlog``."""
        assert self.run_dir is not None
        ctx = self.mission.export_context()
        rec = extract(read_tlog(self.run_dir / TLOG_NAME), ctx)
        return write_outputs(rec, ctx, self.run_dir, source=TLOG_NAME, run=self.run_info())

    # ------------------------------------------------------------------ phases
    def _open(self, guard: Any) -> None:
        m = self.mission
        self.phase = "connect"
        assert self.run_dir is not None
        conns: list[tuple[str, int | None]]
        clocks: list[Clock]
        if self.emulator_process:
            self.emulator = emulator_process.start(m, self.speedup, **self.emulator_options)
            conns = list(zip(self.emulator.connections, self.emulator.sysids, strict=True))
            fleet = FleetClock(self.speedup)
            self.clock = fleet
            # one emulator, one clock: every link feeds the same vehicle clock. One clock per
            # link would anchor each to the fleet's time when first heard, and a link thread
            # starved while 100 connect hears its first sample late: each such delay put the
            # run's time further ahead (2.3x real time measured at 100 vehicles on a loaded
            # machine). Samples from many links arrive out of order: none is a reboot.
            shared = fleet.vehicle_clock(reboot_jump_s=math.inf)
            clocks = [shared] * len(conns)
        elif m.uses_emulator:
            self.emulator = emulator_adapter.start(
                m,
                self.speedup,
                lockstep=self.lockstep,
                paced=not self.driven,
                **self.emulator_options,
            )
            conns = list(zip(self.emulator.connections, self.emulator.sysids, strict=True))
            self.clock = self.emulator.clock
            if self.driven:
                self.driver = Lockstep(
                    self.emulator, self.speedup, self.speedup if self.pace else None
                )
                self.driver.bind(self.driver.enter("runner"))
                self.clock = self.driver
            clocks = [self.clock] * len(conns)
        else:
            conns = [(v.connection.pymavlink, v.sysid) for v in m.vehicles]  # type: ignore[union-attr]
            fleet = FleetClock(self.speedup)
            self.clock = fleet
            # each link on its own vehicle's time: one vehicle's silence stalls no other link
            clocks = [fleet.vehicle_clock() for _ in conns]
        self.tlog = TlogWriter(self.run_dir / TLOG_NAME).open()
        for i, (conn, sysid) in enumerate(conns):
            backend = m.vehicles[i].link
            if backend == "mavsdk" and self.emulator is not None:
                conn = emulator_adapter.mavsdk_connection(self.emulator, i)
            cfg = m.link_config(i, conn, sysid)
            if self.lockstep and self.driver is None:
                # paced: a position at every emulator tick, so each planning instant has its
                # own sample (the driver aligns a stream at the planning rate instead)
                rates = {
                    **cfg.telemetry_hz,
                    "LOCAL_POSITION_NED": 1.0 / emulator_adapter.LOCKSTEP_TICK_S,
                }
                cfg = replace(cfg, telemetry_hz=rates)
            link = make_link(backend, cfg, clocks[i], self.tlog, guard)
            if self.record_setpoint_times and hasattr(link, "record_setpoint_times"):
                link.record_setpoint_times = True
            self.links.append(link)
        if m.traffic is not None:
            self.traffic_link = TrafficLink(
                m.traffic.pymavlink, self.clock, self.tlog, m.gcs_sysid, m.gcs_compid
            )
        # every endpoint bound before any vehicle hears from us: a port in use stops the run here
        if self.traffic_link is not None:
            self.traffic_link.open()
        for link in self.links:
            link.open()
        if self.traffic_link is not None:
            self.traffic_link.start()
        for link in self.links:
            link.start()
        if self.driver is not None:
            self.driver.start(self.links)
        self.status.event(
            f"connecting to {len(self.links)} vehicles "
            f"({'built-in emulator' if m.uses_emulator else 'external'})"
        )

    def _parallel(self, what: str, fn: Any, only_active: bool = False) -> None:
        """``fn(i, link)`` for every vehicle (``only_active``: those still flying the
        formation), each in its own thread (:mod:`.fanout`); the first failure raised."""
        chosen = [i for i in range(len(self.links)) if self.active[i] or not only_active]
        for_each_vehicle(what, self.links, chosen, fn, self.driver, self._interrupt)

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

    def _prepare(self, planner: GcsPlanner) -> None:
        self.phase = "prepare"
        to = self.mission.timeouts
        alt = planner.altitude_m

        def one(i: int, link: VehicleLink) -> None:
            name = link.config.name
            link.wait_armable(to.armable_s)
            m = self.mission
            if m.home is not None and not m.uses_emulator:
                align_to_map(link, m.home, self.clock, to.armable_s, self._interrupt)
            self.status.event(f"{name}: armable; arming")
            arm_when_ready(link, self.clock, to.armable_s, self._interrupt, self.status.event)
            self.status.event(f"{name}: armed; taking off to {alt:g} m")
            link.takeoff(alt, to.takeoff_s)
            p = link.state().pos_ned_m.copy()
            p[2] = -alt
            link.start_offboard(p, to.mode_s)
            self.status.event(f"{name}: {link.state().mode}, holding at N{p[0]:.1f} E{p[1]:.1f}")

        self._parallel("prepare", one)

    def _states(self) -> list[Any]:
        return [link.state() for link in self.links]

    def _check_fleet(self, states: list[Any], offboard_modes: set[str], t_s: float) -> None:
        """Drop out every vehicle whose state says so (:mod:`.watch`) and apply the policy.

        Raises:
            MissionAborted: the policy of a new fault is ``land`` or ``hold`` (the failsafe
                then applies it to the others), or no vehicle is left flying the formation.
        """
        fs = self.mission.failsafe
        fence = getattr(self.guard, "fence", None)
        for i, s in enumerate(states):
            if not self.active[i]:
                continue
            found = fault_of(
                s, offboard_modes, fence, fs.beyond_map_m, self.mission.timeouts.link_loss_s
            )
            if found is None:
                continue
            kind, reason = found
            fault = Fault(i, s.name, kind, reason, t_s)
            self.faults.append(fault)
            self.active[i] = False
            policy = fs.link_loss if kind == LINK_LOSS else fs.vehicle_fault
            logger.error("%s (policy %s: %s)", fault, kind, policy)
            self.status.event(f"FAULT {fault}; failsafe.{kind} = {policy}")
            if policy != "continue":
                err = MissionAborted(reason, s.name)
                err.policy = policy  # type: ignore[attr-defined]
                raise err
            self._drop_out(i)
        if not self.active.any():
            raise MissionAborted("no vehicle left flying the formation")

    def _drop_out(self, i: int) -> None:
        """Land vehicle ``i`` in the background while the others go on (policy ``continue``)."""
        link = self.links[i]
        t = threading.Thread(
            target=lambda: self._failsafe_report.append(
                make_safe(
                    link, "land", self.mission.timeouts.land_s, self.status.event, self._hurry
                )
            ),
            name=f"dropout-{link.config.name}",
            daemon=True,
        )
        t.start()
        self._dropouts.append(t)

    def _join_dropouts(self) -> None:
        """Wait for the background failsafes of dropped-out vehicles (bounded like theirs)."""
        if self.driver is not None and self._dropouts:
            with self.driver.detached():  # they are no parties: time runs on without us
                for t in self._dropouts:
                    t.join()
            return
        for t in self._dropouts:
            t.join()

    def _plan(self, planner: GcsPlanner) -> None:
        self.phase = "plan"
        offboard_modes = {
            link.dialect.offboard.name
            for link in self.links
            if getattr(link, "dialect", None) is not None
        } or {"OFFBOARD"}
        home = self.mission.home or getattr(self.emulator, "home", None)
        self.tracker = TrafficTracker(home) if home is not None else None
        stepped = self.lockstep and self.driver is None
        if stepped:
            self.emulator.take_time()
        elif self.driver is not None:
            # the driver runs pymavlink links only (``driven``), and every one answers commands
            active = [
                lk
                for lk, a in zip(self.links, self.active, strict=True)
                if a and isinstance(lk, CommandLink)
            ]
            align_positions(active, self.mission.rates.plan_hz, self.clock, self._interrupt)
        for link in self.links:
            link.send_text(PLANNING_START_TEXT)
        if self.traffic_link is not None:
            self.traffic_link.send_text(PLANNING_START_TEXT)
        t0 = self.clock.now_s()
        if self.emulator is not None:
            # the scenario's t = 0: moving obstacles leave their first waypoint now
            self.emulator.start_world()
        self.planning_vehicle_s = (t0, t0)
        try:
            self._plan_loop(planner, t0, offboard_modes)
        finally:
            if stepped:
                self.emulator.release_time()
            for link in self.links:
                link.send_text(PLANNING_END_TEXT)

    def _plan_loop(self, planner: GcsPlanner, t0: float, offboard_modes: set[str]) -> None:
        m = self.mission
        period = 1.0 / m.rates.plan_hz
        next_t = t0
        reached_at: float | None = None
        detector = FormationDetector(
            FormationCriterion(m.tolerance_m, m.settle_speed_m_s, m.dwell_s)
        )
        slots = planner.slots_ne_m
        alt = planner.altitude_m
        record = self.record_setpoint_times
        stepped = self.lockstep and self.driver is None  # else the driver moves time
        pace = WallPace(self.speedup, self._interrupt) if stepped and self.pace else None
        if pace is not None:
            pace.restart(self.clock.now_s())
        while True:
            if self._interrupt.is_set():
                raise MissionAborted("interrupted (Ctrl-C / SIGTERM)")
            now = self.clock.now_s()
            if now < next_t - 1e-9:
                if stepped:
                    if pace is not None:
                        pace.wait(next_t, now)
                    self.emulator.advance(next_t - now)
                else:
                    # nothing to wait on but time: the interrupt event is the only early wake-up
                    wait_until(self.clock, self._interrupt.is_set, next_t - now)
                continue
            # behind (a slow tick, a starved machine): skip the missed ticks, keep the period
            # (1 us of slack: a tick never comes twice at one clock reading)
            next_t = next_t + period if now < next_t + period - 1e-6 else now + period
            if stepped:
                self.emulator.await_tick_telemetry(
                    [lk for lk, a in zip(self.links, self.active, strict=True) if a],
                    self._interrupt,
                )
            states = self._states()
            self._check_fleet(states, offboard_modes, now - t0)
            act = self.active.copy()
            pos = np.array([s.pos_ned_m for s in states])
            vel = np.array([s.vel_ned_m_s for s in states])
            self._track_separation(pos[act])
            traffic = self._traffic(now)
            w0 = time.perf_counter()
            sp, vff, yaw = planner.step(now - t0, pos[:, :2], vel[:, :2], traffic)
            self.plan_ticks += 1
            if record:
                self.plan_wall_s.append(time.perf_counter() - w0)
            self.planning_vehicle_s = (t0, now)
            pushed = self._push_setpoints(sp, vff, yaw, alt, act)
            if stepped:
                self.emulator.await_applied(pushed, self._interrupt)
            dist = active_distances(pos[:, :2], slots, act)
            inside = int((dist[act] <= m.tolerance_m).sum())
            self.status.update(
                self.phase,
                now - t0,
                [VehicleRow(s, float(d)) for s, d in zip(states, dist, strict=True)],
                inside,
            )
            # the one formation criterion (the offline simulator's and the log summary's)
            self.formation = detector.update(now - t0, pos[:, :2], slots, vel[:, :2], act)
            if reached_at is None and self.formation.formed:
                reached_at = now
                self.status.event(
                    f"formation first formed after {self.formation.first_formed_s:.1f} s; "
                    f"holding {m.hold_s:g} s"
                )
                self.phase = "hold formation"
            if reached_at is not None and now - reached_at >= m.hold_s:
                break
            if now - t0 > m.timeouts.formation_s:
                raise FormationTimeout(
                    f"formation not reached within {m.timeouts.formation_s:g} s; in formation "
                    f"{inside}/{int(act.sum())}, distances {np.round(dist, 1).tolist()} m",
                    m.timeouts.formation_s,
                )

    def _push_setpoints(
        self, sp: np.ndarray, vff: np.ndarray, yaw: np.ndarray, alt_m: float, act: np.ndarray
    ) -> list[tuple[int, np.ndarray]]:
        """Hand each vehicle still in the formation its setpoint; the ones the links took."""
        targets = {
            i: np.array([sp[i, 0], sp[i, 1], -alt_m]) for i in range(len(self.links)) if act[i]
        }  # a vehicle that dropped out is its own failsafe thread's
        with burst(self.links):  # one run of sends, no link hub round in between
            why = {
                i: self.links[i].set_setpoint(
                    Setpoint(target, np.array([vff[i, 0], vff[i, 1], 0.0]), float(yaw[i]))
                )
                for i, target in targets.items()
            }
        for i, reason in why.items():
            if reason:
                logger.warning(
                    "%s: planner setpoint refused at the link edge: %s",
                    self.links[i].config.name,
                    reason,
                )
        return [(i, target) for i, target in targets.items() if not why[i]]

    def _traffic(self, now_s: float) -> dict[int, np.ndarray]:
        """Moving obstacles heard as ADSB_VEHICLE on any link: ICAO -> map NED position (3,)
        (m) at ``now_s``, dead-reckoned between reports (``traffic.TrafficTracker``)."""
        if self.tracker is None:
            return {}
        sources = [link.traffic() for link in self.links]
        if self.traffic_link is not None:
            sources.append(self.traffic_link.traffic())
        self.tracker.update(merge_reports(sources))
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

        self._parallel(self.phase, one, only_active=True)

    def _failsafe_choice(self, exc: BaseException) -> str:
        """The failsafe action for the vehicles still in the formation after ``exc``."""
        fs = self.mission.failsafe
        if self._interrupt.is_set() or isinstance(exc, KeyboardInterrupt):
            return fs.interrupt
        return str(getattr(exc, "policy", fs.refusal))

    def _failsafe(self, how: str) -> None:
        """Make every vehicle safe, whatever its link did; collect outcomes, raise nothing.

        Vehicles that dropped out are landed (they are out of the formation, and out of our
        control if their link is lost); the others get ``how``.
        """
        hurry = self._hurry.is_set()
        self._interrupt.clear()
        for link in self.links:
            clear = getattr(link, "clear_interrupt", None)
            if clear is not None and not hurry:
                clear()
        how_of = [how if a else "land" for a in self.active]
        with self.driver.detached() if self.driver is not None else _nothing():
            self._failsafe_report.extend(
                make_all_safe(
                    self.links, how_of, self.mission.timeouts.land_s, self.status.event, self._hurry
                )
            )
        self._join_dropouts()

    def _close(self) -> None:
        if self.span.began:
            with contextlib.suppress(Exception):  # a clock that failed reads no end
                self.span.end(self.clock.now_s())
        if self.driver is not None:
            self.driver.stop()
            party = self.driver.current()
            if party is not None:
                self.driver.leave(party)
        if self.traffic_link is not None:
            self.traffic_link.stop()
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


@contextlib.contextmanager
def _nothing() -> Any:
    yield


def run_mission(mission: Mission, **kwargs: Any) -> RunResult:
    """Convenience: ``Runner(mission, **kwargs).run()``."""
    return Runner(mission, **kwargs).run()

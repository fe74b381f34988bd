"""A sweep's MAVLink run: a generated scenario flown by the real ground station, the numbers
read back from its telemetry log.

:func:`fly_mavlink` builds the mission of the scenario (:func:`mission_for`), flies it with
``gcs.runner.Runner(mission, lockstep=True)`` (what ``fcdapf-gcs --speedup max`` does: pymavlink
links over loopback UDP, the built-in emulator in this process, PX4 flavour, event-driven
lockstep, so the run is deterministic and as fast as the threads hand over), then reads the
``.tlog``: every vehicle's LOCAL_POSITION_NED between the ground station's planning-start and
planning-end markers, resampled every ``sim.dt_s`` like an offline run, with the moving obstacles
where the scenario (and so the emulator) puts them, goes through the offline simulator's own
metrics (``planner.metrics.compute_metrics``) and the same row columns (``task.metric_columns``).

How the mission matches the offline twin (the ``fleet_model`` run of the same scenario and
algorithm):

* the formation time limit ``timeouts.formation_s`` is the scenario's ``sim.t_max_s``;
* offline, a run stops once formed for ``sim.stop_hold_s`` with no obstacle moving any more;
  the ground station stops ``hold_s`` after it saw the formation formed, which cannot be before
  ``HOLD_BOUND_SHARE`` x the scenario's lower bound, so ``hold_s`` = ``stop_hold_s`` + what is
  left of the moving obstacles' crossing after that: a formation that a moving obstacle breaks
  later is seen broken, as offline. The vehicles hold at the end, and the failsafe of a
  formation time-out holds too (a landing adds nothing to measure);
* what cannot match: the ground station plans at ``rates.plan_hz`` = 20 Hz (its lowest rate),
  the offline sweep every ``planner_period_s`` = 0.1 s. So each MAVLink row also carries the
  offline 12-state model flown at the ground station's rate (``gcs.offline_twin``, columns
  ``rate_twin_*``): where it agrees with the MAVLink run and not with the 0.1 s twin, the planning
  rate explains a difference, not the stack.

Columns the log cannot give at the offline resolution are left null: ``escapes`` and
``overrides`` (the planner's state stays in the ground station), ``energy_total_j`` (the battery
report covers takeoff, and is in 100 J steps) and ``delta_v_total_m_s`` (telemetry at 20 Hz).

A run with status ``ok`` is a flight that went as planned: formed, or not formed within the time
limit (``gcs.errors.FormationTimeout``). Anything else the ground station stopped for raises
:class:`~fcdapf_mav.sweep.errors.MavlinkRunError` with its reason (an error row).

**Ports**: the emulator sends from OS-assigned ports to the ports the ground station listens on,
drawn from the OS's free ports just before (``gcs.emulator_adapter``); the ground station binds
them exclusively, so two runs never share one. Another process may take a drawn port in the
instant between, which the ground station reports as ``PortInUse`` before any vehicle is
contacted: the run is then started again with new ports, up to ``PORT_ATTEMPTS`` times. Every
address is loopback.

**Logs** (``mavlink_logs``): ``tlog`` (default) keeps ``mav.tlog`` in the run folder
(``fcdapf-gcs export RUN_DIR`` rebuilds CSV, summary and plot from it; about 0.5-2 MB a run),
``all`` lets the ground station export them too, ``none`` flies in a temporary folder.
"""

from __future__ import annotations

import contextlib
import logging
import shutil
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fcdapf_mav.sweep.errors import MavlinkRunError
from fcdapf_mav.sweep.generator import GeneratedScenario
from fcdapf_mav.sweep.spec import RunKey

if TYPE_CHECKING:
    from fcdapf_mav.gcs.mission import Mission
    from fcdapf_mav.gcs.run_result import RunResult
    from fcdapf_mav.planner.sim import SimResult

logger = logging.getLogger(__name__)

LOGS = ("tlog", "all", "none")
"""What a MAVLink run leaves in its folder (module doc)."""
HOLD_BOUND_SHARE = 0.9
"""Share of the lower bound before which no formation forms (module doc): a vehicle beats its
cruise-speed bound by a few per cent at most (``planner.metrics``), and the ground station sees
a formation only after it held for the dwell."""
PORT_ATTEMPTS = 3
"""Starts of a run whose listening port another process took first (module doc)."""


def mission_for(gen: GeneratedScenario, algorithm: str, log_dir: Path) -> Mission:
    """The mission that flies ``gen`` with ``algorithm`` against the built-in emulator."""
    from fcdapf_mav.gcs.mission import parse_mission

    sc = gen.scenario()
    moving_left_s = max(0.0, sc.world.moving.finish_time_s - HOLD_BOUND_SHARE * gen.bound_s)
    doc = {
        "name": f"{gen.scenario_id}-{algorithm}",
        "scenario": {**gen.mapping, "algorithm": {"name": algorithm, "params": {}}},
        "emulator": {"autopilot": "px4"},
        "flight": {
            "at_end": "hold",
            "hold_s": float(sc.sim.stop_hold_s + moving_left_s),
        },
        "timeouts": {"formation_s": float(gen.mapping["sim"]["t_max_s"])},
        "failsafe": {"refusal": "hold"},
        "log": {"dir": str(log_dir)},
    }
    return parse_mission(doc, f"sweep {gen.scenario_id}/{algorithm}")


def fly_mavlink(
    gen: GeneratedScenario,
    algorithm: str,
    key: RunKey,
    out_dir: str | None,
    logs: str = "tlog",
) -> dict[str, Any]:
    """Fly one MAVLink run (module doc); the row's metric columns and ``run_dir``.

    Raises:
        MavlinkRunError: the ground station stopped for anything but the formation's time limit.
        ValueError: ``logs`` is not one of :data:`LOGS`.
    """
    if logs not in LOGS:
        raise ValueError(f"mavlink_logs = {logs!r}: expected one of {list(LOGS)}")
    with tempfile.TemporaryDirectory(prefix="fcdapf-mavlink-") as tmp:
        keep = logs != "none" and out_dir is not None
        run_dir = Path(out_dir) / key.mavlink_dir if keep else Path(tmp) / "run"
        mission = mission_for(gen, algorithm, run_dir.parent)
        result = _fly(mission, run_dir, export=logs == "all")
        cols = _columns(gen, mission, run_dir, result)
    cols["run_dir"] = key.mavlink_dir if keep else None
    return cols


class _GroundStationQuiet:
    """The ground station's log below CRITICAL muted while runs fly in this process: the row
    records why a run stopped, and a worker's log lines (an ERROR for every formation time-out,
    an ordinary outcome in a sweep) would write over the client's progress bar. Counted, so
    runs overlapping in the threads of one worker restore the level after the last."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._runs = 0
        self._level = logging.NOTSET

    @contextlib.contextmanager
    def __call__(self) -> Iterator[None]:
        log = logging.getLogger("fcdapf_mav.gcs")
        with self._lock:
            if self._runs == 0:
                self._level = log.level
                log.setLevel(logging.CRITICAL)
            self._runs += 1
        try:
            yield
        finally:
            with self._lock:
                self._runs -= 1
                if self._runs == 0:
                    log.setLevel(self._level)


_ground_station_quiet = _GroundStationQuiet()


def _fly(mission: Mission, run_dir: Path, export: bool) -> RunResult:
    from fcdapf_mav.gcs.errors import FormationTimeout
    from fcdapf_mav.gcs.runner import Runner

    for attempt in range(1, PORT_ATTEMPTS + 1):
        if run_dir.exists():  # a run cut short before (a stopped sweep) starts afresh
            shutil.rmtree(run_dir)
        run_dir.mkdir(parents=True)
        with _ground_station_quiet():
            result = Runner(mission, lockstep=True, run_dir=run_dir, export=export).run()
        if not result.invalid:
            break
        logger.info("%s: %s (attempt %d); new ports", mission.name, result.reason, attempt)
    if not (result.ok or isinstance(result.error, FormationTimeout)):
        raise MavlinkRunError(f"{mission.name}: {result.reason}") from result.error
    return result


def _columns(
    gen: GeneratedScenario, mission: Mission, run_dir: Path, result: RunResult
) -> dict[str, Any]:
    from fcdapf_mav.gcs.offline_twin import fly_offline_twin
    from fcdapf_mav.planner.fuzzy import default_surface
    from fcdapf_mav.planner.metrics import compute_metrics
    from fcdapf_mav.sweep.task import metric_columns

    res = telemetry_as_run(gen, mission, run_dir, result)
    m = compute_metrics(res, (gen.bound_s, np.asarray(gen.shortest_path_m)))
    cols = metric_columns(gen, res, m)
    cols.update(escapes=None, overrides=None, energy_total_j=None, delta_v_total_m_s=None)
    twin = compute_metrics(
        fly_offline_twin(mission, surface=default_surface()),
        (gen.bound_s, np.asarray(gen.shortest_path_m)),
    )
    cols["rate_twin_formed"] = twin.formed
    cols["rate_twin_collisions"] = twin.vehicle_collisions + twin.obstacle_collisions
    cols["rate_twin_first_formed_s"] = (
        float(twin.first_formed_s) if np.isfinite(twin.first_formed_s) else None
    )
    return cols


def telemetry_as_run(
    gen: GeneratedScenario, mission: Mission, run_dir: Path, result: RunResult
) -> SimResult:
    """The planning phase of the run's ``.tlog`` as an offline :class:`SimResult`: positions
    and velocities ``(T, N, 3)`` every ``sim.dt_s`` from the planning start (t = 0, the
    scenario's time) to the planning end, linear between telemetry samples.

    Raises:
        MavlinkRunError: the log holds no planning phase, or a vehicle's telemetry is missing.
    """
    from fcdapf_mav.logs.export import TLOG_NAME
    from fcdapf_mav.logs.summary import interpolate
    from fcdapf_mav.logs.tlog import read_tlog
    from fcdapf_mav.logs.tracks import extract
    from fcdapf_mav.planner.sim import SimResult

    sc = mission.scenario
    rec = extract(read_tlog(run_dir / TLOG_NAME), mission.export_context())
    t0, t1 = rec.planning_start_s, rec.planning_end_s
    if t0 is None or t1 is None:
        raise MavlinkRunError(f"{mission.name}: the log holds no planning start and end markers")
    sysids = [v.sysid if v.sysid is not None else i + 1 for i, v in enumerate(mission.vehicles)]
    tracks = [rec.vehicles.get(s) for s in sysids]
    if any(tr is None or tr.t_s.size < 2 for tr in tracks):
        raise MavlinkRunError(f"{mission.name}: no position telemetry from every vehicle")
    t1 = min(t1, *(float(tr.t_s[-1]) for tr in tracks))
    dt = float(gen.mapping["sim"]["dt_s"])
    t_log = t0 + dt * np.arange(int(np.floor((t1 - t0) / dt + 1e-9)) + 1)
    pos = np.stack([interpolate(tr, t_log) for tr in tracks], axis=1)
    vel = np.stack(
        [
            np.stack([np.interp(t_log, tr.t_s, tr.vel_ned_m_s[:, c]) for c in range(3)], -1)
            for tr in tracks
        ],
        axis=1,
    )
    t = t_log - t0
    moving = np.array([sc.world.moving.positions_at(float(x)) for x in t]).reshape(
        t.size, len(sc.world.moving), 2
    )
    n = sc.n
    return SimResult(
        scenario=sc,
        algorithm=sc.algorithm,
        t_s=t,
        pos_ned_m=pos,
        vel_ned_m_s=vel,
        status=np.zeros((t.size, n), np.int8),
        overridden=np.zeros((t.size, n), bool),
        moving_ne_m=moving,
        exit="formed" if result.ok else "timeout",
        ticks=result.plan_ticks,
        wall_time_s=result.wall_s,
        escapes=None,
        energy_j=None,
    )

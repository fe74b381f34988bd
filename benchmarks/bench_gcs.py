"""Ground-station benchmark (run by hand): setpoint stream, wall time, highest speedup.

    python benchmarks/bench_gcs.py [--quick] [--write] [--json FILE]

Everything takes about 10 minutes on an idle machine; ``--quick`` skips the 3-vehicle speedup-1 run
and shortens the ladder; ``--write`` writes ``docs/performance-gcs.md`` and its block of
``docs/performance.md``; ``--json`` keeps the raw numbers.

Every run is the real thing: ``Runner`` -> pymavlink links -> loopback UDP -> the built-in
emulator in the same process (what ``fcdapf-gcs --mission M --speedup K`` does).

1. Setpoint interval per vehicle while planning (p50, p99, max; vehicle time and wall time), for
   3 vehicles (``missions/v_formation.yaml``) and 30 vehicles (a generated mission: 30 vehicles in
   a row on a 200 m map, each flying 40 m north to its slot).
2. Wall time of ``v_formation`` at speedup 1, and a speedup ladder: the highest speedup at which
   the wall-clock run still reaches formation (with the emulator's achieved vehicle/wall ratio).
3. Time to formation per experiment x algorithm: lockstep runs (deterministic) next to the offline
   simulator with the same 12-state model (``planner.fleet_model``).
4. Lockstep wall time of ``v_formation`` as ``fcdapf-gcs --mission missions/v_formation.yaml
   --lockstep`` flies it (speedup 1): the event-driven driver (``gcs.lockstep``) against the paced
   lockstep it replaced (``Runner(paced_lockstep=True)``: a pacer at the speedup outside planning,
   the runner stepping and polling while planning), in the same run; the driver's runs must be
   the same flight.
5. ``--speedup K`` as the command flies it (the event-driven lockstep paced at K): every K the
   same flight, none lost as a failsafe.
6. Many vehicles in real time (``--wall-clock``, speedup 1): the 30-vehicle row mission with the
   emulator in the ground station's process (the baseline) and in a process of its own
   (``--emulator-process``), and ``missions/v_formation_100.yaml`` in a process of its own:
   setpoint intervals (pooled and the worst vehicle's p99), vehicle/wall ratio, the processor
   share of the ground station's and the emulator's process, links reported lost, formed.
   ``--many`` runs this section alone (about 5 minutes), printing its table.

``--baseline REV`` measures sections 4 (the driven runs) and 6 of the package at git revision
REV too, in the same run (``pages.measure_at_revision``), and the page shows them beside the
present figures.

This script measures; the page and its headline rows are written from the numbers by
``benchmarks/gcs_page.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from gcs_page import lockstep_markdown, many_markdown, markdown, paced_markdown
from pages import (
    add_baseline_arguments,
    argv,
    command_line,
    machine_facts,
    measure_at_revision,
    revision_name,
    write_page,
)

from fcdapf_mav.gcs.mission import Mission, load_mission, parse_mission
from fcdapf_mav.gcs.offline_twin import fly_offline_twin
from fcdapf_mav.gcs.runner import Runner, RunResult
from fcdapf_mav.gcs.status import StatusBoard
from fcdapf_mav.planner.fuzzy import default_surface
from fcdapf_mav.planner.metrics import compute_metrics

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
EXPERIMENTS = ("v_formation", "v_formation_exp2", "v_formation_exp3")
ALGORITHMS = ("fcd", "fcdapf", "fcdapf_geo")


def with_algorithm(m: Mission, algorithm: str, formation_s: float = 90.0) -> Mission:
    return dataclasses.replace(
        m,
        scenario=dataclasses.replace(m.scenario, algorithm=algorithm),
        timeouts=dataclasses.replace(m.timeouts, formation_s=formation_s),
    )


def row_mission(n: int, log_dir: Path) -> Mission:
    """``n`` vehicles 6 m apart in a row, each flying 40 m north to its slot (no obstacles)."""
    vehicles = [
        {
            "name": f"v{i:02d}",
            "role": "leader" if i == 0 else "follower",
            "start_cells": [10 + 6 * i, 40],
            "goal_cells": [10 + 6 * i, 80],
        }
        for i in range(n)
    ]
    doc = {
        "name": f"row{n}",
        "scenario": {
            "name": f"row{n}",
            "map": {"size_cells": [200, 120], "m_per_cell": 1.0, "altitude_m": 10.0},
            "vehicles": vehicles,
            "formation": {"type": "explicit"},
            "algorithm": {"name": "fcdapf"},
        },
        "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0},
        "flight": {"at_end": "land", "hold_s": 2.0},
        "timeouts": {"formation_s": 60.0},
        "log": {"dir": str(log_dir)},
    }
    return parse_mission(doc, "row.yaml")


def _outcome(res: RunResult) -> dict[str, Any]:
    """What every row reports of a run: formed or why not, when, how close."""
    return {
        "ok": res.ok,
        "reason": res.reason,
        "first_formed_s": res.first_formed_s,
        "min_separation_m": res.min_separation_m,
    }


def fly(
    m: Mission,
    speedup: float,
    run_dir: Path,
    lockstep: bool = False,
    emulator_process: bool = False,
) -> dict[str, Any]:
    """One run; ``emulator_process``: the emulator in a child process (``fcdapf-gcs
    --emulator-process``), its counters read as it stops."""
    runner = Runner(
        m,
        speedup=speedup,
        run_dir=run_dir,
        record_setpoint_times=True,
        lockstep=lockstep,
        emulator_process=emulator_process,
    )
    t0, cpu0 = time.perf_counter(), time.process_time()
    res: RunResult = runner.run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    emu = runner.emulator
    if emulator_process:
        st = emu.final_stats or {}
        vehicle_s, emu_wall = st.get("vehicle_time_s", 0.0), st.get("wall_time_s", 0.0)
        ratio = vehicle_s / emu_wall if emu_wall > 0 else 0.0
        lag, emu_cpu = st.get("lag_resets"), st.get("cpu_s")
    else:
        es = emu.emulator.stats()
        vehicle_s, ratio, lag, emu_cpu = es.vehicle_time_s, es.speed_ratio, es.lag_resets, None
    out: dict[str, Any] = {
        **_outcome(res),
        "wall_s": wall,
        "vehicle_s": vehicle_s,
        "speed_ratio": ratio,
        "lag_resets": lag,
        "gcs_cpu_share": cpu / wall,
        "emulator_cpu_share": None if emu_cpu is None else emu_cpu / wall,
        "links_lost": sum(1 for link in runner.links if getattr(link, "link_losses", 0)),
        "plan_ticks": res.plan_ticks,
        "plan_ms_p50": 1e3 * float(np.median(res.plan_wall_s)) if res.plan_wall_s else None,
    }
    if res.planning_vehicle_s is not None:
        out.update(_intervals(res))
        t_a, t_b = res.planning_vehicle_s
        # planning ticks per vehicle second: the runner skips the ticks it is too late for
        out["plan_hz"] = res.plan_ticks / (t_b - t_a) if t_b > t_a else None
    return out


def _ms(x: np.ndarray) -> dict[str, float]:
    return {
        "p50": 1e3 * float(np.percentile(x, 50)),
        "p99": 1e3 * float(np.percentile(x, 99)),
        "max": 1e3 * float(x.max()),
    }


def _intervals(res: RunResult) -> dict[str, Any]:
    """Setpoint intervals from 0.5 s after the planning start to its end: all vehicles pooled
    (vehicle and wall time), and the worst vehicle's own p99 (vehicle time)."""
    assert res.planning_vehicle_s is not None
    t_a, t_b = res.planning_vehicle_s
    dv, dw = [], []
    for name, tv in res.setpoint_times_s.items():
        tv_arr = np.array(tv)
        tw_arr = np.array(res.setpoint_wall_s[name])
        keep = (tv_arr > t_a + 0.5) & (tv_arr < t_b)
        dv.append(np.diff(tv_arr[keep]))
        dw.append(np.diff(tw_arr[keep]))
    v = np.concatenate(dv) if dv else np.zeros(0)
    if not v.size:
        return {}
    per_vehicle = [1e3 * float(np.percentile(d, 99)) for d in dv if d.size]
    return {
        "interval_vehicle_ms": _ms(v),
        "interval_wall_ms": _ms(np.concatenate(dw)),
        "worst_vehicle_p99_ms": max(per_vehicle),
    }


class EventTimes(StatusBoard):
    """A quiet status board that keeps the wall time of the first event (connecting) and of
    the last one (the last vehicle landed): the flight's wall time, without start-up and
    export."""

    def __init__(self) -> None:
        super().__init__(quiet=True)
        self.first: float | None = None
        self.last: float | None = None

    def event(self, text: str) -> None:
        now = time.perf_counter()
        self.first = now if self.first is None else self.first
        self.last = now


def lockstep_wall(m: Mission, paced: bool, run_dir: Path) -> dict[str, Any]:
    """One ``--lockstep`` run at speedup 1 (the CLI's default), timed."""
    board = EventTimes()
    runner = Runner(m, run_dir=run_dir, status=board, lockstep=True, paced_lockstep=paced)
    t0 = time.perf_counter()
    res = runner.run()
    wall = time.perf_counter() - t0
    vehicle = runner.emulator.emulator.time_s
    flight = (board.last or t0) - (board.first or t0)
    return {
        **_outcome(res),
        "vehicle_s": vehicle,
        "run_wall_s": wall,
        "flight_wall_s": flight,
        "advances": runner.driver.advances if runner.driver is not None else None,
    }


def paced(m: Mission, speedup: float | None, run_dir: Path) -> dict[str, Any]:
    """One run as ``fcdapf-gcs --speedup K`` flies it (event-driven lockstep paced at K;
    ``None``: ``--speedup max``)."""
    k = 12.0 if speedup is None else speedup
    runner = Runner(m, speedup=k, run_dir=run_dir, lockstep=True, pace=speedup is not None)
    res = runner.run()
    return {
        **_outcome(res),
        "vehicle_s": res.span.vehicle_s,
        "flight_wall_s": res.span.wall_s,
        "achieved": res.span.achieved_speedup,
        "advances": runner.driver.advances if runner.driver is not None else None,
        "pace_waits": runner.driver.pace.waits if runner.driver and runner.driver.pace else None,
    }


def offline_ttf(m: Mission, algorithm: str) -> float:
    return float(compute_metrics(fly_offline_twin(m, algorithm, t_max_s=90.0)).first_formed_s)


MANY = (
    ("30 vehicles (row), emulator in the ground station's process", "row30", False),
    ("30 vehicles (row), emulator in its own process", "row30", True),
    ("100 vehicles (`v_formation_100`), emulator in its own process", "v_formation_100", True),
)
"""Section 6: label, mission, ``--emulator-process``. The first row is the way the ground
station flew many vehicles before the emulator could run in a process of its own: the
baseline, measured in the same run."""


def many_vehicles(tmp: Path) -> dict[str, Any]:
    """Section 6: ``fcdapf-gcs --mission M --wall-clock [--emulator-process]`` at speedup 1."""
    out: dict[str, Any] = {}
    for label, name, own_process in MANY:
        m = row_mission(30, tmp) if name == "row30" else load_mission(MISSIONS / f"{name}.yaml")
        n = len(m.vehicles)
        out[label] = {
            "vehicles": n,
            **fly(m, 1.0, tmp / f"many_{len(out)}", emulator_process=own_process),
            "load_after": os.getloadavg()[0],
        }
        print(label, json.dumps(out[label]), flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the speedup-1 run")
    ap.add_argument("--write", action="store_true", help="write docs/performance-gcs.md")
    ap.add_argument("--json", help="also write the raw numbers to this file")
    ap.add_argument(
        "--lockstep-runs", type=int, default=3, help="driven lockstep runs of section 4"
    )
    ap.add_argument(
        "--many",
        action="store_true",
        help="only section 6 (30 and 100 vehicles in real time); not with --write",
    )
    add_baseline_arguments(ap)
    args = ap.parse_args()
    if args.many and args.write:
        ap.error("--many measures one section: --write writes the whole page")
    logging.basicConfig(level=logging.ERROR)
    facts = machine_facts()
    default_surface()  # compiled once per process, outside every measurement
    tmp = Path(tempfile.mkdtemp(prefix="bench_gcs_"))
    exp1 = load_mission(MISSIONS / "v_formation.yaml")
    results: dict[str, Any] = {"machine": facts}
    if args.json_out:  # what --baseline runs at another revision: sections 4 (driven) and 6
        driven = [
            lockstep_wall(exp1, False, tmp / f"base_driven_{k}") for k in range(args.lockstep_runs)
        ]
        out = {"lockstep_driven": driven, "many": many_vehicles(tmp)}
        Path(args.json_out).write_text(json.dumps(out, default=float) + "\n")
        return 0
    baseline = None
    if args.baseline:
        print(f"baseline: the package at {args.baseline}", flush=True)
        baseline = measure_at_revision(
            args.baseline, "bench_gcs.py", ["--lockstep-runs", str(args.lockstep_runs)]
        )
        baseline["rev"] = revision_name(args.baseline)
        results["baseline"] = baseline
    if args.many:
        results["many"] = many_vehicles(tmp)
        print(many_markdown(results["many"])[0])
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=1, default=float) + "\n")
        return 0

    # 1. setpoint stream: 3 and 30 vehicles
    stream: dict[str, Any] = {}
    for label, mission, k in (
        ("3 vehicles (`v_formation`), speedup 1", exp1, 1.0),
        ("3 vehicles (`v_formation`), speedup 8", exp1, 8.0),
        ("30 vehicles (generated row mission), speedup 1", row_mission(30, tmp), 1.0),
    ):
        if args.quick and k == 1.0 and label.startswith("3 "):
            continue
        stream[label] = fly(mission, k, tmp / f"stream_{len(stream)}")
        print(label, json.dumps(stream[label]), flush=True)
    results["stream"] = stream

    # 2. speedup ladder (wall clock)
    ladder: dict[str, Any] = {}
    for k in (4.0, 8.0, 12.0, 16.0, 24.0, 40.0) if not args.quick else (8.0, 16.0, 40.0):
        ladder[str(k)] = fly(exp1, k, tmp / f"ladder_{k:g}")
        print("ladder", k, json.dumps(ladder[str(k)]), flush=True)
    results["ladder"] = ladder

    # 3. first formed: lockstep vs offline (12-state model)
    ttf: dict[str, Any] = {}
    for name in EXPERIMENTS:
        base = load_mission(MISSIONS / f"{name}.yaml")
        for alg in ALGORITHMS:
            m = with_algorithm(base, alg, formation_s=60.0)
            r = fly(m, 12.0, tmp / f"ls_{name}_{alg}", lockstep=True)
            r["offline_s"] = offline_ttf(m, alg)
            ttf[f"{name}/{alg}"] = r
            print("lockstep", name, alg, json.dumps(r), flush=True)
    results["first_formed"] = ttf

    # 4. lockstep wall time: the paced baseline and the event-driven driver, same process
    wall: dict[str, Any] = {"paced": [], "driven": []}
    wall["paced"].append(lockstep_wall(exp1, True, tmp / "wall_paced"))
    print("lockstep paced", json.dumps(wall["paced"][-1]), flush=True)
    for k in range(args.lockstep_runs):
        wall["driven"].append(lockstep_wall(exp1, False, tmp / f"wall_driven_{k}"))
        print("lockstep driven", json.dumps(wall["driven"][-1]), flush=True)
    results["lockstep_wall"] = wall

    # 5. --speedup K as the command flies it (paced lockstep): absorbed, the same flight
    runs: dict[str, Any] = {"max": paced(exp1, None, tmp / "paced_max")}
    print("paced max", json.dumps(runs["max"]), flush=True)
    for k in (10.0, 40.0, 1000.0) if args.quick else (1.0, 10.0, 40.0, 1000.0):
        runs[f"{k:g}"] = paced(exp1, k, tmp / f"paced_{k:g}")
        print("paced", k, json.dumps(runs[f"{k:g}"]), flush=True)
    results["paced"] = runs

    # 6. many vehicles in real time: in-process (the baseline) and the emulator's own process
    results["many"] = many_vehicles(tmp)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float) + "\n")
    text, heads = markdown(stream, ladder, ttf, facts, command_line("bench_gcs.py", argv()))
    wall_text, wall_heads = lockstep_markdown(wall, baseline)
    paced_text, paced_heads = paced_markdown(runs, ladder)
    many_text, many_heads = many_markdown(results["many"], baseline)
    text += wall_text + paced_text + many_text
    heads = many_heads + wall_heads + paced_heads + heads
    print(text)
    if args.write:
        write_page("gcs", text, heads, command_line("bench_gcs.py", argv()), facts)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Ground-station benchmark (run by hand): setpoint stream, wall time, highest speedup.

    /work/venv/bin/python benchmarks/bench_gcs.py            # everything, ~5 minutes
    /work/venv/bin/python benchmarks/bench_gcs.py --quick    # no speedup-1 run, shorter ladder

Every run is the real thing: ``Runner`` -> pymavlink links -> loopback UDP -> the built-in
emulator in the same process (what ``fcdapf-gcs --mission M --speedup K`` does).

1. Setpoint interval per vehicle while planning (p50, p99, max; vehicle time and wall time), for
   3 vehicles (``missions/v_formation.yaml``) and 30 vehicles (a generated mission: 30 vehicles in
   a row on a 200 m map, each flying 40 m north to its slot).
2. Wall time of ``v_formation`` at speedup 1, and a speedup ladder: the highest speedup at which
   the wall-clock run still reaches formation (with the emulator's achieved vehicle/wall ratio).
3. Time to formation per experiment x algorithm: lockstep runs (deterministic) next to the offline
   simulator with the same 12-state model (``planner.fleet_model``).

Prints Markdown (copied into docs/performance-gcs.md); ``--json FILE`` keeps the raw numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from fcdapf_mav.gcs.mission import Mission, load_mission, parse_mission
from fcdapf_mav.gcs.runner import Runner, RunResult
from fcdapf_mav.planner.fleet_model import FleetModel
from fcdapf_mav.planner.fuzzy import default_surface
from fcdapf_mav.planner.metrics import compute_metrics
from fcdapf_mav.planner.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
EXPERIMENTS = ("v_formation", "v_formation_exp2", "v_formation_exp3")
ALGORITHMS = ("fcd", "fcdapf", "fcdapf_geo")


def machine() -> str:
    model = "?"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    nproc = subprocess.run(["nproc"], capture_output=True, text=True, check=False).stdout.strip()
    return f"{model}, nproc = {nproc}, Python {platform.python_version()}"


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


def fly(m: Mission, speedup: float, run_dir: Path, lockstep: bool = False) -> dict[str, Any]:
    runner = Runner(
        m, speedup=speedup, run_dir=run_dir, record_setpoint_times=True, lockstep=lockstep
    )
    t0 = time.perf_counter()
    res: RunResult = runner.run()
    wall = time.perf_counter() - t0
    st = runner.emulator.emulator.stats()
    out: dict[str, Any] = {
        "ok": res.ok,
        "reason": res.reason,
        "time_to_formation_s": res.time_to_formation_s,
        "min_separation_m": res.min_separation_m,
        "wall_s": wall,
        "vehicle_s": st.vehicle_time_s,
        "speed_ratio": st.speed_ratio,
        "lag_resets": st.lag_resets,
        "plan_ticks": res.plan_ticks,
        "plan_ms_p50": 1e3 * float(np.median(res.plan_wall_s)) if res.plan_wall_s else None,
    }
    if res.planning_vehicle_s is not None:
        t_a, t_b = res.planning_vehicle_s
        dv, dw = [], []
        for name, tv in res.setpoint_times_s.items():
            tv_arr = np.array(tv)
            tw_arr = np.array(res.setpoint_wall_s[name])
            keep = (tv_arr > t_a + 0.5) & (tv_arr < t_b)
            dv.append(np.diff(tv_arr[keep]))
            dw.append(np.diff(tw_arr[keep]))
        v = np.concatenate(dv) if dv else np.zeros(0)
        w = np.concatenate(dw) if dw else np.zeros(0)
        if v.size:
            out["interval_vehicle_ms"] = {
                "p50": 1e3 * float(np.percentile(v, 50)),
                "p99": 1e3 * float(np.percentile(v, 99)),
                "max": 1e3 * float(v.max()),
            }
            out["interval_wall_ms"] = {
                "p50": 1e3 * float(np.percentile(w, 50)),
                "p99": 1e3 * float(np.percentile(w, 99)),
                "max": 1e3 * float(w.max()),
            }
    return out


def offline_ttf(m: Mission, algorithm: str) -> float:
    sc = m.scenario
    res = simulate(sc, algorithm, model=FleetModel(sc.n), t_max_s=90.0)
    return float(compute_metrics(res).time_to_formation_s)


def fmt(x: Any, nd: int = 1) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the speedup-1 run")
    ap.add_argument("--json", help="also write the raw numbers to this file")
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    default_surface()  # compiled once per process, outside every measurement
    tmp = Path(tempfile.mkdtemp(prefix="bench_gcs_"))
    exp1 = load_mission(MISSIONS / "v_formation.yaml")
    results: dict[str, Any] = {"machine": machine()}

    # 1. setpoint stream: 3 and 30 vehicles
    stream: dict[str, Any] = {}
    for label, mission, k in (
        ("3 vehicles, speedup 1", exp1, 1.0),
        ("3 vehicles, speedup 8", exp1, 8.0),
        ("30 vehicles, speedup 1", row_mission(30, tmp), 1.0),
    ):
        if args.quick and k == 1.0 and label.startswith("3 "):
            continue
        stream[label] = fly(mission, k, tmp / label.replace(" ", "_").replace(",", ""))
        print(label, json.dumps(stream[label]), flush=True)
    results["stream"] = stream

    # 2. speedup ladder (wall clock)
    ladder: dict[str, Any] = {}
    for k in (4.0, 8.0, 12.0, 16.0, 24.0) if not args.quick else (8.0, 16.0):
        ladder[str(k)] = fly(exp1, k, tmp / f"ladder_{k:g}")
        print("ladder", k, json.dumps(ladder[str(k)]), flush=True)
    results["ladder"] = ladder

    # 3. time to formation: lockstep vs offline (12-state model)
    ttf: dict[str, Any] = {}
    for name in EXPERIMENTS:
        base = load_mission(MISSIONS / f"{name}.yaml")
        for alg in ALGORITHMS:
            m = with_algorithm(base, alg, formation_s=60.0)
            r = fly(m, 12.0, tmp / f"ls_{name}_{alg}", lockstep=True)
            r["offline_s"] = offline_ttf(m, alg)
            ttf[f"{name}/{alg}"] = r
            print("lockstep", name, alg, json.dumps(r), flush=True)
    results["time_to_formation"] = ttf
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float) + "\n")

    print()
    print(f"Machine: {results['machine']}")
    print()
    print(
        "| run | p50 vehicle (ms) | p99 vehicle (ms) | max vehicle (ms) | p50 wall (ms) "
        "| p99 wall (ms) | speed ratio | formed |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, r in stream.items():
        iv, iw = r.get("interval_vehicle_ms", {}), r.get("interval_wall_ms", {})
        print(
            f"| {label} | {fmt(iv.get('p50'))} | {fmt(iv.get('p99'))} | {fmt(iv.get('max'))} | "
            f"{fmt(iw.get('p50'))} | {fmt(iw.get('p99'))} | {fmt(r['speed_ratio'], 2)} | "
            f"{'yes' if r['ok'] else 'no: ' + r['reason'][:60]} |"
        )
    print()
    print(
        "| speedup | formed | time to formation (s) | wall (s) | vehicle (s) | achieved ratio "
        "| lag resets | setpoint p99 vehicle (ms) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for k, r in ladder.items():
        iv = r.get("interval_vehicle_ms", {})
        print(
            f"| {float(k):g} | {'yes' if r['ok'] else 'no'} | {fmt(r['time_to_formation_s'], 2)} | "
            f"{fmt(r['wall_s'])} | {fmt(r['vehicle_s'])} | {fmt(r['speed_ratio'], 1)} | "
            f"{r['lag_resets']} | {fmt(iv.get('p99'))} |"
        )
    print()
    print(
        "| experiment | algorithm | lockstep: formed | t form (s) | offline 12-state (s) "
        "| diff | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for key, r in ttf.items():
        name, alg = key.split("/")
        t, ref = r["time_to_formation_s"], r["offline_s"]
        diff = f"{100 * (t - ref) / ref:+.1f} %" if t is not None and np.isfinite(ref) else "-"
        print(
            f"| {name} | `{alg}` | {'yes' if r['ok'] else 'no'} | {fmt(t, 2)} | {fmt(ref, 2)} | "
            f"{diff} | {fmt(r['wall_s'])} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Ground-station benchmark (run by hand): setpoint stream, wall time, highest speedup.

    python benchmarks/bench_gcs.py [--quick] [--write] [--json FILE]

Everything takes about 5 minutes on an idle machine; ``--quick`` skips the 3-vehicle speedup-1 run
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

"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from pages import argv, command_line, machine_facts, page_head, write_page

from fcdapf_mav.gcs.mission import Mission, load_mission, parse_mission
from fcdapf_mav.gcs.runner import Runner, RunResult
from fcdapf_mav.gcs.status import StatusBoard
from fcdapf_mav.planner.fleet_model import FleetModel
from fcdapf_mav.planner.fuzzy import default_surface
from fcdapf_mav.planner.metrics import compute_metrics
from fcdapf_mav.planner.sim import simulate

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


def fly(m: Mission, speedup: float, run_dir: Path, lockstep: bool = False) -> dict[str, Any]:
    runner = Runner(
        m, speedup=speedup, run_dir=run_dir, record_setpoint_times=True, lockstep=lockstep
    )
    t0 = time.perf_counter()
    res: RunResult = runner.run()
    wall = time.perf_counter() - t0
    st = runner.emulator.emulator.stats()
    out: dict[str, Any] = {
        **_outcome(res),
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


def paced_markdown(
    runs: dict[str, Any], ladder: dict[str, Any]
) -> tuple[str, list[tuple[str, str, str]]]:
    """Section 5 (``--speedup K`` with back-pressure) and its headline row."""
    ref = runs.get("max")
    lines = [
        "",
        "## `--speedup K` as the command flies it: vehicle time waits for the ground station",
        "",
        "`Runner(mission, speedup=K, lockstep=True, pace=True)`: the event-driven lockstep, the",
        "emulator's clock capped at K x the wall clock (`max`: uncapped). *Flight*: first",
        "connection to the last vehicle command (`summary.json` `run`). *Same flight*: time to",
        "formation, minimum separation and the driver's advances equal to the `max` run's. The",
        "wall-clock ladder above (`--wall-clock`, the emulator on its own clock) is the baseline.",
        "",
        "| --speedup | formed | time to formation (s) | min separation (m) | flight wall (s) "
        "| achieved | pace waits | same flight as max |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def key(r: dict[str, Any]) -> tuple[Any, ...]:
        return (r["first_formed_s"], r["min_separation_m"], r["advances"])

    for label, r in runs.items():
        same = "-" if ref is None or label == "max" else ("yes" if key(r) == key(ref) else "**no**")
        lines.append(
            f"| {label} | {'yes' if r['ok'] else 'no: ' + str(r['reason'])[:40]} | "
            f"{fmt(r['first_formed_s'], 2)} | {fmt(r['min_separation_m'], 4)} | "
            f"{fmt(r['flight_wall_s'], 2)} | {fmt(r['achieved'], 1)}x | {r['pace_waits']} | "
            f"{same} |"
        )
    all_same = ref is not None and all(key(r) == key(ref) and r["ok"] for r in runs.values())
    wall_ok = [float(k) for k, r in ladder.items() if r["ok"]]
    wall_fail = [float(k) for k, r in ladder.items() if not r["ok"]]
    lines += [
        "",
        (
            "Every `--speedup` above flies the same flight, formed, none lost as a failsafe."
            if all_same
            else "**Not every `--speedup` flew the same flight.**"
        ),
    ]
    heads: list[tuple[str, str, str]] = []
    if runs:
        top = max((float(k) for k in runs if k != "max"), default=None)
        heads.append(
            (
                "highest `--speedup` that flies the same flight (built-in emulator)",
                (f"every K measured (up to {top:g} and max)" if all_same else "see section 5")
                + f"; max achieved {fmt(ref['achieved'] if ref else None, 1)}x; "
                + "`--wall-clock` baseline: formed at "
                + (", ".join(f"{k:g}" for k in wall_ok) or "none")
                + (", failed at " + ", ".join(f"{k:g}" for k in wall_fail) if wall_fail else ""),
                "never a failsafe (issue 10)",
            )
        )
    return "\n".join(lines) + "\n", heads


def offline_ttf(m: Mission, algorithm: str) -> float:
    sc = m.scenario
    res = simulate(sc, algorithm, model=FleetModel(sc.n), t_max_s=90.0)
    return float(compute_metrics(res).first_formed_s)


def fmt(x: Any, nd: int = 1) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the speedup-1 run")
    ap.add_argument("--write", action="store_true", help="write docs/performance-gcs.md")
    ap.add_argument("--json", help="also write the raw numbers to this file")
    ap.add_argument(
        "--lockstep-runs", type=int, default=3, help="driven lockstep runs of section 4"
    )
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    facts = machine_facts()
    default_surface()  # compiled once per process, outside every measurement
    tmp = Path(tempfile.mkdtemp(prefix="bench_gcs_"))
    exp1 = load_mission(MISSIONS / "v_formation.yaml")
    results: dict[str, Any] = {"machine": facts}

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
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float) + "\n")
    text, heads = markdown(stream, ladder, ttf, facts, command_line("bench_gcs.py", argv()))
    wall_text, wall_heads = lockstep_markdown(wall)
    paced_text, paced_heads = paced_markdown(runs, ladder)
    text += wall_text + paced_text
    heads = wall_heads + paced_heads + heads
    print(text)
    if args.write:
        write_page("gcs", text, heads, command_line("bench_gcs.py", argv()), facts)
    return 0


def lockstep_markdown(wall: dict[str, Any]) -> tuple[str, list[tuple[str, str, str]]]:
    """Section 4 and its headline row."""
    lines = [
        "",
        "## Lockstep wall time (`fcdapf-gcs --mission missions/v_formation.yaml --speedup max`)",
        "",
        "`Runner(mission, lockstep=True)`, unpaced, as `--speedup max` flies it. *Flight*: from",
        "the first status event (connecting) to the last vehicle landed and disarmed; *run*: all",
        "of `Runner.run()`, with the emulator's start and the export of the `.tlog` to CSV,",
        "summary and PNG. Speed-up = vehicle time / wall time. *paced*: the lockstep this",
        "replaced (`paced_lockstep=True`, still what MAVSDK links fly): a pacer at the speedup",
        "outside planning, the runner stepping the emulator and polling for telemetry while",
        "planning. *driven*: `gcs.lockstep`, every hand-off an event.",
        "",
        "| lockstep | run | vehicle (s) | flight wall (s) | flight speed-up | run wall (s) "
        "| run speed-up | time to formation (s) | min separation (m) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for kind in ("paced", "driven"):
        for k, r in enumerate(wall[kind]):
            lines.append(
                f"| {kind} | {k + 1} | {fmt(r['vehicle_s'])} | {fmt(r['flight_wall_s'], 2)} | "
                f"{fmt(r['vehicle_s'] / r['flight_wall_s'], 1)}x | {fmt(r['run_wall_s'], 2)} | "
                f"{fmt(r['vehicle_s'] / r['run_wall_s'], 1)}x | "
                f"{fmt(r['first_formed_s'], 2)} | {fmt(r['min_separation_m'], 4)} |"
            )
    driven = wall["driven"]
    same = len({(r["first_formed_s"], r["min_separation_m"], r["advances"]) for r in driven})
    lines += [
        "",
        f"The {len(driven)} driven runs are "
        + ("the same flight" if same == 1 else "**not** the same flight")
        + " (time to formation, minimum separation and the driver's advances equal; the test"
        " `tests/gcs/test_lockstep.py` compares every message of two runs).",
    ]
    heads: list[tuple[str, str, str]] = []
    if driven and wall["paced"]:
        best = min(driven, key=lambda r: r["flight_wall_s"])
        base = wall["paced"][0]
        heads.append(
            (
                "`v_formation` at `--speedup max` (lockstep, deterministic)",
                f"flight **{fmt(best['flight_wall_s'], 2)} s** wall for "
                f"{fmt(best['vehicle_s'])} s ({fmt(best['vehicle_s'] / best['flight_wall_s'], 1)}"
                f"x), whole run {fmt(best['run_wall_s'], 2)} s; paced baseline "
                f"{fmt(base['flight_wall_s'], 1)} s ("
                f"{fmt(base['vehicle_s'] / base['flight_wall_s'], 2)}x)",
                ">= 30x (issue 10)",
            )
        )
    return "\n".join(lines) + "\n", heads


def _formed(r: dict[str, Any]) -> str:
    if r["ok"]:
        return f"yes ({fmt(r['first_formed_s'])} s)"
    return "no: " + str(r["reason"])[:60]


def markdown(
    stream: dict[str, Any],
    ladder: dict[str, Any],
    ttf: dict[str, Any],
    facts: dict[str, str],
    cmd: str,
) -> tuple[str, list[tuple[str, str, str]]]:
    """The page and its headline rows, from the measured runs."""
    lines = [
        *page_head("Ground-station performance", "bench_gcs.py", cmd, facts),
        "Every run is the real thing: `Runner` -> one pymavlink link (thread) per vehicle ->",
        "loopback UDP -> the built-in emulator (12-state model, PX4 flavour) in the same process,",
        "the planner ticking at 20 Hz, the run exporting its `.tlog` / CSV / summary / PNG at the",
        "end (included in the wall times). Setpoint intervals are measured from 0.5 s after the",
        "planning start to its end, all vehicles pooled. The 30-vehicle mission: 30 vehicles 6 m",
        "apart in a row on a 200 x 120 m map, each flying 40 m north to its slot.",
        "",
        "## Setpoint interval per vehicle while planning",
        "",
        "| run | p50 vehicle (ms) | p99 vehicle (ms) | max vehicle (ms) | p50 wall (ms) "
        "| p99 wall (ms) | vehicle/wall ratio | formed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in stream.items():
        iv, iw = r.get("interval_vehicle_ms", {}), r.get("interval_wall_ms", {})
        lines.append(
            f"| {label} | {fmt(iv.get('p50'))} | {fmt(iv.get('p99'))} | {fmt(iv.get('max'))} | "
            f"{fmt(iw.get('p50'))} | {fmt(iw.get('p99'))} | {fmt(r['speed_ratio'], 2)} | "
            f"{_formed(r)} |"
        )
    lines += [
        "",
        "## Speed-up ladder (`v_formation`, fcdapf, wall clock)",
        "",
        "| speedup asked | formed | time to formation (s) | wall (s) | vehicle (s) "
        "| achieved ratio | lag resets | setpoint p99 vehicle (ms) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, r in ladder.items():
        iv = r.get("interval_vehicle_ms", {})
        lines.append(
            f"| {float(k):g} | {'yes' if r['ok'] else 'no'} | {fmt(r['first_formed_s'], 2)} "
            f"| {fmt(r['wall_s'])} | {fmt(r['vehicle_s'])} | {fmt(r['speed_ratio'], 1)} | "
            f"{r['lag_resets']} | {fmt(iv.get('p99'))} |"
        )
    formed_k = [float(k) for k, r in ladder.items() if r["ok"]]
    top = max(formed_k) if formed_k else None
    lines += [
        "",
        (
            f"Highest speed-up asked that still reaches formation: **{top:g}** (achieved "
            f"{fmt(ladder[str(top)]['speed_ratio'], 1)}x, {fmt(ladder[str(top)]['wall_s'])} s "
            "wall)."
            if top is not None
            else "No speed-up of the ladder reached formation."
        ),
        "",
        "## Time to formation: lockstep over MAVLink against the offline 12-state simulator",
        "",
        "| experiment | algorithm | lockstep: formed | t form (s) | offline 12-state (s) "
        "| diff | wall (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, r in ttf.items():
        name, alg = key.split("/")
        t, ref = r["first_formed_s"], r["offline_s"]
        diff = f"{100 * (t - ref) / ref:+.1f} %" if t is not None and np.isfinite(ref) else "-"
        lines.append(
            f"| {name} | `{alg}` | {'yes' if r['ok'] else 'no'} | {fmt(t, 2)} | {fmt(ref, 2)} | "
            f"{diff} | {fmt(r['wall_s'])} |"
        )
    heads = []
    for label, r in stream.items():
        if r["speed_ratio"] is None:
            continue
        iv, iw = r.get("interval_vehicle_ms", {}), r.get("interval_wall_ms", {})
        heads.append(
            (
                f"setpoint interval while planning, {label}",
                f"p50 **{fmt(iv.get('p50'))} ms**, p99 {fmt(iv.get('p99'))} ms (vehicle time); "
                f"p99 {fmt(iw.get('p99'))} ms wall; process at {fmt(r['speed_ratio'], 2)}x",
                ">= 20 Hz, never stalled",
            )
        )
    real = stream.get("3 vehicles (`v_formation`), speedup 1")
    if real is not None:
        heads.append(
            (
                "`v_formation` wall time at `--speedup 1`",
                f"{fmt(real['wall_s'])} s for {fmt(real['vehicle_s'])} s of vehicle time "
                f"(formation after {fmt(real['first_formed_s'])} s)",
                "-",
            )
        )
    if top is not None:
        heads.append(
            (
                "highest speed-up that still reaches formation",
                f"asked {top:g}x (achieved {fmt(ladder[str(top)]['speed_ratio'], 1)}x)",
                "-",
            )
        )
    return "\n".join(lines) + "\n", heads


if __name__ == "__main__":
    sys.exit(main())

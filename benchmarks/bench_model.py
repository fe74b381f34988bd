"""Real-time factor of the fleet simulation: model + flight controller, and the model alone.

Run by hand (not a test), on one core:

    NUMBA_NUM_THREADS=1 python benchmarks/bench_model.py            # print the table
    NUMBA_NUM_THREADS=1 python benchmarks/bench_model.py --write    # also docs/performance-model.md

Real-time factor (RTF) = simulated seconds per wall-clock second at dt = 2 ms, the median of
``--repeats`` timed runs after a warm-up (which also absorbs numba compilation). "model +
controller" is ``Fleet.step`` (behaviours, cascade, saturated mixing, RK4, ground contact, land
detector, energy: one compiled call); every vehicle flies a position step with a yaw change, so
the controller does real work. "model alone" is ``dynamics.rk4_fleet`` with fixed rotor speeds.
Each ``step`` call advances ``--chunk`` physics steps; ``--chunk 1`` shows the per-call overhead
an emulator pays when it steps once per physics tick.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba is imported

import argparse
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

from fcdapf_mav.control.api import SP_POS, SP_YAW, Behaviour
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.model.dynamics import rk4_fleet

DT_S = 0.002
TARGETS = {3: 100.0, 1000: 2.0}  # issue 2: >= 100x real time for N = 3, >= 2x for N = 1000
DOC = Path(__file__).resolve().parents[1] / "docs" / "performance-model.md"


def _flying_fleet(n: int) -> Fleet:
    rng = np.random.default_rng(1)
    start = np.column_stack([rng.uniform(-100, 100, (n, 2)), -rng.uniform(5.0, 30.0, n)])
    fleet = Fleet(n, dt_s=DT_S, pos_ned=start)
    for i in range(n):
        fleet.set_setpoint(i, SP_POS | SP_YAW, pos_ned=start[i] + [8.0, -6.0, -3.0], yaw_rad=1.5)
        fleet.set_behaviour(i, Behaviour.SETPOINT)
        fleet.arm(i)
    return fleet


def _median_rtf(run, sim_s: float, repeats: int) -> float:
    run()  # warm-up (compiles on the first call of the process)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        walls.append(time.perf_counter() - t0)
    return sim_s / statistics.median(walls)


def bench_fleet(n: int, sim_s: float, chunk: int, repeats: int) -> float:
    """RTF of ``Fleet.step`` for ``n`` vehicles, ``sim_s`` simulated seconds per timed run."""
    fleet = _flying_fleet(n)
    calls = max(1, round(sim_s / (DT_S * chunk)))

    def run() -> None:
        for _ in range(calls):
            fleet.step(chunk)

    return _median_rtf(run, calls * chunk * DT_S, repeats)


def bench_model(n: int, sim_s: float, repeats: int) -> float:
    """RTF of the model's RK4 alone (``rk4_fleet``, rotor speeds held at hover)."""
    af = Airframe()
    params = af.packed()
    x = np.zeros((n, 12))
    x[:, 2] = -10.0
    omega = np.full((n, 4), af.omega_hover)
    steps = max(1, round(sim_s / DT_S))
    return _median_rtf(lambda: rk4_fleet(x, omega, params, DT_S, steps), steps * DT_S, repeats)


def machine() -> dict[str, str]:
    """CPU model, core count and versions, for the record."""
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        cpu = next(
            (ln.split(":", 1)[1].strip() for ln in lscpu.splitlines() if "Model name" in ln), "?"
        )
    except (OSError, subprocess.CalledProcessError):
        cpu = platform.processor() or "?"
    return {
        "cpu": cpu,
        "nproc": str(os.cpu_count()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "?"),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[1, 3, 100, 1000], help="fleet sizes")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per case (median)")
    ap.add_argument("--chunk", type=int, default=50, help="physics steps per Fleet.step call")
    ap.add_argument("--write", action="store_true", help=f"write {DOC.relative_to(DOC.parents[1])}")
    args = ap.parse_args(argv)

    rows = []
    for n in args.n:
        sim_s = max(0.5, min(20.0, 2000.0 / n))  # ~1-2 s of wall time per run
        rtf = bench_fleet(n, sim_s, args.chunk, args.repeats)
        rtf1 = bench_fleet(n, sim_s / 4, 1, args.repeats) if n <= 100 else float("nan")
        model = bench_model(n, sim_s, args.repeats)
        target = TARGETS.get(n)
        ok = "" if target is None else ("yes" if rtf >= target else "NO")
        rows.append((n, rtf, rtf1, model, target, ok))
        one = "      -" if rtf1 != rtf1 else f"{rtf1:8.1f}x"
        print(
            f"N={n:5d}  model+controller {rtf:10.1f}x  (step(1): {one})  "
            f"model alone {model:10.1f}x  target {target or '-'}  {ok}",
            flush=True,
        )
    info = machine()
    print("; ".join(f"{k} {v}" for k, v in info.items()))
    if args.write:
        DOC.write_text(_markdown(rows, info, args))
        print(f"wrote {DOC}")
    return 0 if all(r[5] != "NO" for r in rows) else 1


def _markdown(rows, info, args) -> str:
    lines = [
        "# Performance of the model and the flight controller",
        "",
        "Real-time factor (simulated seconds per wall second) at dt = 2 ms on one core,",
        f"median of {args.repeats} runs, measured by `benchmarks/bench_model.py`:",
        "",
        "```",
        "NUMBA_NUM_THREADS=1 python benchmarks/bench_model.py --write",
        "```",
        "",
        f"| N | model + controller (`Fleet.step({args.chunk})`) | same, `Fleet.step(1)` "
        "| model alone (`rk4_fleet`) | target | met |",
        "|---:|---:|---:|---:|---:|:---:|",
    ]
    for n, rtf, rtf1, model, target, ok in rows:
        one = "-" if rtf1 != rtf1 else f"{rtf1:,.0f}x"
        lines.append(
            f"| {n} | {rtf:,.1f}x | {one} | {model:,.1f}x | "
            f"{'-' if target is None else f'>= {target:g}x'} | {ok or '-'} |"
        )
    lines += [
        "",
        "Machine: " + ", ".join(f"{k} {v}" for k, v in info.items()) + ".",
        "",
        "## What is measured",
        "",
        "* **model + controller**: `Fleet.step(n)`, one numba-compiled call per `n` physics",
        "  steps that runs, per vehicle and step, the behaviour logic, the whole PX4-style cascade",
        "  (every step, 500 Hz), the saturated mixer, the RK4 of eqs (1)-(12), ground contact, the",
        "  land detector and the energy integral. Every vehicle flies a position step and a yaw",
        "  turn.",
        "* **`Fleet.step(1)`**: the same with one Python call per physics step (the per-call",
        "  overhead is about 2 us), as an emulator that steps once per tick would pay.",
        "* **model alone**: `fcdapf_mav.model.dynamics.rk4_fleet`, rotor speeds held at hover.",
        "",
        "## Why it is fast enough",
        "",
        "* numba (declared in pyproject): the step is a fused scalar kernel with no allocation per",
        "  step and no Python per vehicle. A vectorised NumPy RK4 of the model alone made about",
        "  16x (N = 3) and 4x (N = 1000) here: its cost is temporaries and dispatch, not flops.",
        "* The loop is vehicle-outer, step-inner (vehicles do not interact within a call), so a",
        "  vehicle's 12 states and controller memory stay in L1 for the whole call.",
        "* Everything, including the model's `rk4_into`, is inlined at numba-IR level into the",
        "  one kernel (`inline='always'`) and compiled with `error_model='numpy'` (no zero-",
        "  division checks). A vehicle-step costs about 0.5 us: RK4 (4 derivative evaluations,",
        "  24 sin/cos) plus the cascade (about 12 transcendental functions: Euler -> quaternion,",
        "  yaw weighting, yaw setpoint) plus mixer, ground, land detector and energy.",
        "* Compilation is cached on disk (`cache=True`, only `kernel.fleet_step`, guarded by a",
        "  stamp of the sources it compiles in): about 5.5 s once, 0.5 s to load after.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())

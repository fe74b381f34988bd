"""Real-time factor of the fleet simulation: model + flight controller, and the model alone.

Run by hand (not a test), on one core:

    python benchmarks/bench_model.py            # print the table
    python benchmarks/bench_model.py --write    # also docs/performance-model.md, overview block

(``NUMBA_NUM_THREADS`` is set to 1 before numba loads unless given.)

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
import statistics
import sys
import time

import numpy as np
from pages import argv, command_line, machine_facts, machine_line, write_page

from fcdapf_mav.control.api import SP_POS, SP_YAW, Behaviour
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.model.dynamics import rk4_fleet

DT_S = 0.002
TARGETS = {3: 100.0, 1000: 2.0}
"""Real-time factor targets: >= 100x for N = 3 (an emulator with headroom), >= 2x for N = 1000."""


def _flying_fleet(n: int) -> Fleet:
    rng = np.random.default_rng(1)
    start = np.column_stack([rng.uniform(-100, 100, (n, 2)), -rng.uniform(5.0, 30.0, n)])
    fleet = Fleet(n, dt_s=DT_S, pos_ned=start)
    for i in range(n):
        fleet.set_setpoint(i, SP_POS | SP_YAW, pos_ned=start[i] + [8.0, -6.0, -3.0], yaw_rad=1.5)
        fleet.set_behaviour(i, Behaviour.SETPOINT)
        fleet.arm(i)
    return fleet


def _median_rtf(run, sim_s: float, repeats: int) -> tuple[float, float]:
    """(median RTF, wall seconds of the warm-up run, which compiles or loads the kernel)."""
    t0 = time.perf_counter()
    run()  # warm-up (compiles on the first call of the process)
    warm_s = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        walls.append(time.perf_counter() - t0)
    return sim_s / statistics.median(walls), warm_s


def bench_fleet(n: int, sim_s: float, chunk: int, repeats: int) -> tuple[float, float]:
    """RTF of ``Fleet.step`` for ``n`` vehicles, ``sim_s`` simulated seconds per timed run, and
    the warm-up's wall time."""
    fleet = _flying_fleet(n)
    calls = max(1, round(sim_s / (DT_S * chunk)))

    def run() -> None:
        for _ in range(calls):
            fleet.step(chunk)

    return _median_rtf(run, calls * chunk * DT_S, repeats)


def bench_model(n: int, sim_s: float, repeats: int) -> tuple[float, float]:
    """RTF of the model's RK4 alone (``rk4_fleet``, rotor speeds held at hover)."""
    af = Airframe()
    params = af.packed()
    x = np.zeros((n, 12))
    x[:, 2] = -10.0
    omega = np.full((n, 4), af.omega_hover)
    steps = max(1, round(sim_s / DT_S))
    return _median_rtf(lambda: rk4_fleet(x, omega, params, DT_S, steps), steps * DT_S, repeats)


def main(argv_: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[1, 3, 100, 1000], help="fleet sizes")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per case (median)")
    ap.add_argument("--chunk", type=int, default=50, help="physics steps per Fleet.step call")
    ap.add_argument(
        "--write",
        action="store_true",
        help="write docs/performance-model.md and its overview block",
    )
    args = ap.parse_args(argv_)
    facts = machine_facts()
    facts["NUMBA_NUM_THREADS"] = os.environ.get("NUMBA_NUM_THREADS", "?")
    rows = []
    first_call_s = None
    for n in args.n:
        sim_s = max(0.5, min(20.0, 2000.0 / n))  # ~1-2 s of wall time per run
        rtf, warm = bench_fleet(n, sim_s, args.chunk, args.repeats)
        first_call_s = warm if first_call_s is None else first_call_s
        rtf1 = bench_fleet(n, sim_s / 4, 1, args.repeats)[0] if n <= 100 else float("nan")
        model = bench_model(n, sim_s, args.repeats)[0]
        target = TARGETS.get(n)
        ok = "" if target is None else ("yes" if rtf >= target else "NO")
        rows.append((n, rtf, rtf1, model, target, ok))
        one = "      -" if rtf1 != rtf1 else f"{rtf1:8.1f}x"
        print(
            f"N={n:5d}  model+controller {rtf:10.1f}x  (step(1): {one})  "
            f"model alone {model:10.1f}x  target {target or '-'}  {ok}",
            flush=True,
        )
    print("; ".join(f"{k} {v}" for k, v in facts.items()))
    if args.write:
        cmd = command_line("bench_model.py", argv())
        text, heads = _markdown(rows, facts, args, cmd, first_call_s or float("nan"))
        write_page("model", text, heads, cmd, facts)
    return 0 if all(r[5] != "NO" for r in rows) else 1


def _markdown(rows, facts, args, cmd: str, first_call_s: float) -> tuple[str, list]:
    lines = [
        "# Performance of the model and the flight controller",
        "",
        "Real-time factor (simulated seconds per wall second) at dt = 2 ms on one core,",
        f"median of {args.repeats} runs, measured and written by `benchmarks/bench_model.py`:",
        "",
        "```",
        cmd,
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
    by_n = {r[0]: r for r in rows}
    small = next((r for r in rows if r[2] == r[2]), None)  # smallest N with a step(1) figure
    overhead_us = (
        1e6 * DT_S * (1.0 / small[2] - 1.0 / small[1]) if small is not None else float("nan")
    )
    big = rows[-1]
    vehicle_step_us = 1e6 * DT_S / big[1] / big[0]
    lines += [
        "",
        machine_line(facts),
        "",
        "## What is measured",
        "",
        "* **model + controller**: `Fleet.step(n)`, one numba-compiled call per `n` physics",
        "  steps that runs, per vehicle and step, the behaviour logic, the whole PX4-style cascade",
        "  (every step, 500 Hz), the saturated mixer, the RK4 of eqs (1)-(12), ground contact, the",
        "  land detector and the energy integral. Every vehicle flies a position step and a yaw",
        "  turn.",
        "* **`Fleet.step(1)`**: the same with one Python call per physics step, as an emulator",
        "  that steps once per tick would pay"
        + (
            f": the call itself costs about {overhead_us:.1f} us (N = {small[0]}: step(1) against"
            f" step({args.chunk}))."
            if small is not None
            else "."
        ),
        "* **model alone**: `fcdapf_mav.model.dynamics.rk4_fleet`, rotor speeds held at hover.",
        "",
        "## Why it is fast enough",
        "",
        "* numba (declared in pyproject): the step is a fused scalar kernel with no allocation per",
        "  step and no Python per vehicle.",
        "* The loop is vehicle-outer, step-inner (vehicles do not interact within a call), so a",
        "  vehicle's 12 states and controller memory stay in L1 for the whole call.",
        "* Everything, including the model's `rk4_into`, is inlined at numba-IR level into the",
        "  one kernel (`inline='always'`) and compiled with `error_model='numpy'` (no zero-",
        f"  division checks). A vehicle-step costs {vehicle_step_us:.2f} us here (N = {big[0]}):",
        "  RK4 (4 derivative evaluations) plus the cascade, mixer, ground, land detector and",
        "  energy.",
        "* Compilation is cached on disk (`cache=True` on `kernel.fleet_step`, guarded by a stamp",
        f"  of the sources it compiles in): the first call of this run took {first_call_s:.1f} s",
        "  (compiling, or loading the cached kernel).",
        "",
    ]
    heads = [
        (
            f"model + controller, N = {n}, dt = 2 ms, one core",
            f"**{rtf:,.1f}x** real time",
            "-" if target is None else f">= {target:g}x",
        )
        for n, rtf, _, _, target, _ in rows
        if n in TARGETS
    ]
    alone = " / ".join(f"{by_n[n][3]:,.1f}x" for n in by_n if n in TARGETS)
    heads.append(
        (
            "model alone (RK4 of eqs 1-12), N = "
            + " / ".join(str(n) for n in by_n if n in TARGETS),
            alone,
            "-",
        )
    )
    return "\n".join(lines), heads


if __name__ == "__main__":
    sys.exit(main())

"""Sweep throughput benchmark (run by hand on a quiet machine, not a test).

    python benchmarks/bench_sweep.py [--scenarios 40] [--workers 1 2] [--write]

Runs the same sweep (the default generator, every algorithm, point masses) from scratch on a local
Dask cluster of each worker count, one after the other, and reports side by side: runs/s over the
whole call (cluster start, worker imports and fuzzy-surface compilation included) and the steady
rate between the first and the last finished run, with the time a 2,000-scenario x 4-algorithm
sweep would take at that rate. ``--baseline REV`` measures the package at git revision REV too,
in the same run (a shared machine's speed changes from day to day: only a side-by-side is a
comparison). The machine's load average is printed with the numbers: on a
shared machine a rate is only as good as the load it was measured under. ``--write`` writes
``docs/performance-sweep.md`` and its block of ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from pages import (
    add_baseline_arguments,
    argv,
    command_line,
    machine_facts,
    measure_at_revision,
    page_head,
    revision_name,
    write_page,
)

from fcdapf_mav.sweep.engine import run_sweep
from fcdapf_mav.sweep.spec import spec_from_mapping


def measure(n_scenarios: int, workers: int, seed: int) -> dict[str, float]:
    spec = spec_from_mapping({"name": f"bench-{workers}", "seed": seed, "scenarios": n_scenarios})
    stamps: list[float] = []
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        out = run_sweep(
            spec, Path(tmp), workers=workers, on_result=lambda _: stamps.append(time.perf_counter())
        )
    steady = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else float("nan")
    return {
        "runs": out.completed,
        "errors": out.errors,
        "wall_s": out.wall_time_s,
        "overall_runs_s": out.runs_per_s,
        "steady_runs_s": steady,
    }


def main(argv_: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=40)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--write", action="store_true", help="write docs/performance-sweep.md")
    add_baseline_arguments(ap)
    args = ap.parse_args(argv_)
    facts = machine_facts()
    load0 = os.getloadavg()[0]
    rows = []
    for w in args.workers:
        r = measure(args.scenarios, w, args.seed)
        rows.append((w, r))
        print(f"workers={w}: {r}", file=sys.stderr)
    if args.json_out:
        Path(args.json_out).write_text(json.dumps([[w, r] for w, r in rows]))
        return 0
    base: dict[int, dict] = {}
    if args.baseline:
        same = ["--scenarios", str(args.scenarios), "--seed", str(args.seed), "--workers"]
        got = measure_at_revision(
            args.baseline, "bench_sweep.py", [*same, *(str(w) for w in args.workers)]
        )
        base = {int(w): r for w, r in got}
    load1 = os.getloadavg()[0]
    cmd = command_line("bench_sweep.py", argv() if argv_ is None else argv_)
    lines = [
        *page_head("Sweep throughput", "bench_sweep.py", cmd, facts),
        f"{args.scenarios} scenarios x 4 algorithms (point masses), default generator, seed "
        f"{args.seed}, each worker count from scratch on a local Dask cluster; load average "
        f"{load0:.2f} before, {load1:.2f} after."
        + (
            f" *Baseline*: the same measurement of the package at "
            f"{revision_name(args.baseline)}, in the same run (`--baseline`)."
            if base
            else ""
        ),
        "",
        "| package | workers | runs | errors | wall (s) | runs/s overall | runs/s steady "
        "| 2,000 x 4 runs at the steady rate (min) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    heads = []
    measured = [("this tree", w, r) for w, r in rows]
    measured += [
        (f"baseline {revision_name(args.baseline)}", w, base[w]) for w, _ in rows if w in base
    ]
    for who, w, r in measured:
        eta_min = 8000 / r["steady_runs_s"] / 60.0
        lines.append(
            f"| {who} | {w} | {r['runs']} | {r['errors']} | {r['wall_s']:.1f} | "
            f"{r['overall_runs_s']:.2f} | {r['steady_runs_s']:.2f} | {eta_min:.0f} |"
        )
        if who != "this tree":
            continue
        was = (
            f" (baseline {base[w]['steady_runs_s']:.2f} runs/s in the same run)"
            if w in base
            else ""
        )
        heads.append(
            (
                f"sweep throughput, {w} worker{'s' * (w > 1)} (point masses)",
                f"**{r['steady_runs_s']:.2f} runs/s** steady (2,000 x 4 runs in {eta_min:.0f} min)"
                + was,
                "2,000 x 4 in <= 20 min",
            )
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        write_page("sweep", text, heads, cmd, facts)
    return 0


if __name__ == "__main__":
    sys.exit(main())

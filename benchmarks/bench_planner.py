"""Planner benchmark (run by hand, not a test).

    python benchmarks/bench_planner.py [--quick] [--write]

``--write`` writes ``docs/performance-planner.md`` and its block of ``docs/performance.md``.

Measures, on this machine:

1. one planner tick for all vehicles (sensing + window potentials + fuzzy + setpoints + safety)
   for N = 3, 30, 300 vehicles on a 100 x 100 and a 1000 x 1000 cell map (1 m cells), median of
   repeated ticks while the vehicles move, per algorithm; plus the one-off construction cost
   (rasterising the map, and the geodesic fields of ``fcdapf_geo``);
2. the fuzzy rule base: skfuzzy ``compute()`` per call vs the compiled lookup;
3. the offline simulation speed of each experiment (simulated seconds per wall-clock second).

Targets: <= 1 ms per tick for 3 vehicles on 100 x 100; growth no worse than linear in N;
lookup >= 100 x faster than ``compute()``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from pages import argv, command_line, machine_facts, page_head, write_page

from fcdapf_mav.planner.algorithms import PlannerParams, make_planner
from fcdapf_mav.planner.algorithms.window import KDTREE_MIN_VEHICLES
from fcdapf_mav.planner.fuzzy import ExactFuzzy, build_control_system, default_surface
from fcdapf_mav.planner.grid import GridMap, World
from fcdapf_mav.planner.obstacles import CircleObstacle, ObstacleSet, PolygonObstacle
from fcdapf_mav.planner.scenario import load_scenario
from fcdapf_mav.planner.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
ALGORITHMS = ("fcd", "fcdapf", "fcdapf_geo")


def make_world(size: int, rng: np.random.Generator) -> World:
    """A size x size map (1 m cells) with obstacles covering a few percent of it."""
    scale = size / 100.0
    obstacles: list[CircleObstacle | PolygonObstacle] = [
        CircleObstacle((20.0 * scale, 25.0 * scale), 6.0),
        CircleObstacle((25.0 * scale, 80.0 * scale), 6.0),
        CircleObstacle((80.0 * scale, 50.0 * scale), 6.0),
        CircleObstacle((80.0 * scale, 40.0 * scale), 6.0),
        PolygonObstacle(
            (
                (50.0 * scale, 40.0 * scale),
                (53.0 * scale, 40.0 * scale),
                (53.0 * scale, 60.0 * scale),
                (50.0 * scale, 60.0 * scale),
            )
        ),
    ]
    for _ in range(int(4 * scale)):  # more obstacles on the big map, each of similar size
        c = rng.uniform(0.1 * size, 0.9 * size, 2)
        obstacles.append(CircleObstacle((float(c[0]), float(c[1])), float(rng.uniform(3, 8))))
    return World(GridMap(size, size, 1.0), ObstacleSet.of(obstacles), safety_radius_m=1.5)


def free_points(world: World, n: int, rng: np.random.Generator, min_gap: float) -> np.ndarray:
    occ = world.static_occupancy()
    pts: list[np.ndarray] = []
    size = world.grid.size_ne_m
    while len(pts) < n:
        p = rng.uniform(2.0, size - 2.0)
        c = world.grid.cell_of(p)
        if occ[c[0], c[1]]:
            continue
        if pts and np.min(np.linalg.norm(np.array(pts) - p, axis=1)) < min_gap:
            continue
        pts.append(p)
    return np.array(pts)


def bench_tick(algorithm: str, size: int, n: int, repeats: int) -> tuple[float, float, float]:
    """(median tick ms, p90 tick ms, construction s) for one configuration."""
    rng = np.random.default_rng(size * 1000 + n)
    world = make_world(size, rng)
    gap = min(2.5, 0.5 * size / np.sqrt(n))
    pos = free_points(world, n, rng, gap)
    goals = free_points(world, n, rng, gap)
    surface = default_surface()
    t0 = time.perf_counter()
    planner = make_planner(algorithm, world, goals, surface=surface)
    build_s = time.perf_counter() - t0
    vel = np.zeros((n, 2))
    times = []
    for k in range(repeats + 5):
        t1 = time.perf_counter()
        out = planner.tick(0.1 * k, pos, vel)
        dt = time.perf_counter() - t1
        if k >= 5:
            times.append(dt)
        vel = out.vel_ff_ned_m_s[:, :2]
        pos = out.setpoint_ned_m[:, :2]
    ms = np.array(times) * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 90)), build_s


def bench_fuzzy(repeats: int) -> dict[str, float]:
    surface = default_surface()
    exact = ExactFuzzy(build_control_system())
    rng = np.random.default_rng(1)
    pts = np.column_stack(
        [rng.uniform(0, 25, repeats), rng.uniform(0, 10, repeats), rng.uniform(-3, 3, repeats)]
    )
    t_exact = []
    for d, c, h in pts:
        t0 = time.perf_counter()
        exact(d, c, h)
        t_exact.append(time.perf_counter() - t0)
    t_lookup = []
    for d, c, h in pts:
        t0 = time.perf_counter()
        surface.lookup(d, c, h)
        t_lookup.append(time.perf_counter() - t0)
    batch = rng.uniform(0, 1, (300, 3)) * [25, 10, 6] - [0, 0, 3]
    t_batch = []
    for _ in range(200):
        t0 = time.perf_counter()
        surface.lookup(batch[:, 0], batch[:, 1], batch[:, 2])
        t_batch.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    default_surface.cache_clear()
    default_surface()
    compile_s = time.perf_counter() - t0
    return {
        "compute_us": statistics.median(t_exact) * 1e6,
        "lookup_us": statistics.median(t_lookup) * 1e6,
        "lookup300_us": statistics.median(t_batch) * 1e6,
        "compile_s": compile_s,
    }


def bench_sims() -> list[tuple[str, str, float, float]]:
    surface = default_surface()
    rows = []
    for name in ("exp1_static", "exp2_static4", "exp3_moving", "trap_u"):
        sc = load_scenario(ROOT / "missions" / f"{name}.yaml")
        for alg in ("fcd", "fcdapf", "fcdapf_geo"):
            res = simulate(sc, alg, surface=surface)
            rows.append((name, alg, float(res.t_s[-1]), res.wall_time_s))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write docs/performance-planner.md")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    repeats = 20 if args.quick else 100
    facts = machine_facts()
    cmd = command_line("bench_planner.py", argv())
    default_surface()  # compile once before timing anything
    lines = [
        *page_head("Planner performance", "bench_planner.py", cmd, facts),
        f"Single-threaded. Times are medians over {repeats} ticks after warm-up.",
        "",
        "## Planner tick (all vehicles: sensing, window potentials, fuzzy, setpoints, safety)",
        "",
        "| map (cells) | N | algorithm | tick median (ms) | tick p90 (ms) | per vehicle (us) | "
        "construction (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    ticks: dict[tuple[int, int, str], float] = {}
    for size in (100, 1000):
        for n in (3, 30, 300):
            for alg in ALGORITHMS:
                if alg == "fcdapf_geo" and size == 1000 and n == 300:
                    fields_gb = n * size * size * 4 / 1e9  # one float32 field per distinct goal
                    lines.append(
                        f"| {size} x {size} | {n} | `{alg}` | not run | | | "
                        f"{n} geodesic fields of {size} x {size} float32 = {fields_gb:.1f} GB |"
                    )
                    continue
                med, p90, build = bench_tick(alg, size, n, repeats)
                ticks[(size, n, alg)] = med
                lines.append(
                    f"| {size} x {size} | {n} | `{alg}` | {med:.3f} | {p90:.3f} | "
                    f"{med / n * 1e3:.0f} | {build:.3f} |"
                )
                print(lines[-1], flush=True)
    fz = bench_fuzzy(300 if args.quick else 1000)
    lines += [
        "",
        "## Fuzzy rule base",
        "",
        "| what | time |",
        "|---|---|",
        f"| skfuzzy `compute()`, one input triple | {fz['compute_us']:.0f} us |",
        f"| compiled lookup, one input triple | {fz['lookup_us']:.1f} us |",
        f"| compiled lookup, 300 triples in one call | {fz['lookup300_us']:.1f} us |",
        f"| speed-up, one triple | {fz['compute_us'] / fz['lookup_us']:.0f} x |",
        f"| speed-up per triple, batch of 300 | "
        f"{fz['compute_us'] / (fz['lookup300_us'] / 300):.0f} x |",
        f"| compiling the surface (once per process) | {fz['compile_s']:.2f} s |",
        "",
        "## Offline simulation speed (kinematic point masses, 20 ms step, planner at 10 Hz)",
        "",
        "| mission | algorithm | simulated (s) | wall (s) | faster than real time |",
        "|---|---|---|---|---|",
    ]
    sims = bench_sims()
    for name, alg, sim_s, wall_s in sims:
        lines.append(f"| {name} | `{alg}` | {sim_s:.1f} | {wall_s:.2f} | {sim_s / wall_s:.0f} x |")
    small = {alg: ticks[(100, 3, alg)] for alg in ALGORITHMS}
    growth = {alg: ticks[(100, 300, alg)] / ticks[(100, 3, alg)] for alg in ALGORITHMS}
    big = {alg: ticks[(1000, 3, alg)] / ticks[(100, 3, alg)] for alg in ALGORITHMS}
    speedup = fz["compute_us"] / fz["lookup_us"]
    rng = np.random.default_rng(0)
    n_obs = {size: len(make_world(size, rng).static.obstacles) for size in (100, 1000)}
    neighbours = PlannerParams().max_neighbours

    def verdict(ok: bool) -> str:
        return "met" if ok else "NOT met"

    lines += [
        "",
        "## Against the targets",
        "",
        "- Tick for 3 vehicles on 100 x 100 (target <= 1 ms): "
        + ", ".join(f"`{a}` {v:.2f} ms" for a, v in small.items())
        + f": {verdict(max(small.values()) <= 1.0)}.",
        "- Growth in N (target: no worse than linear): from N = 3 to N = 300 (100 x the vehicles)"
        " the tick grows "
        + ", ".join(f"`{a}` x{v:.1f}" for a, v in growth.items())
        + f": {verdict(max(growth.values()) <= 100.0)}. Per-vehicle cost falls with N (fixed "
        f"numpy overhead per tick); repulsion uses at most {neighbours} nearest neighbours (k-d "
        f"tree from {KDTREE_MIN_VEHICLES} vehicles), so the cost is O(N log N) with a small log "
        "term.",
        "- Map size: 100 x 100 -> 1000 x 1000 at N = 3 changes the tick by "
        + ", ".join(f"`{a}` x{v:.2f}" for a, v in big.items())
        + ": the window evaluation does not depend on the map. (The big map also has "
        f"{n_obs[1000]} obstacles instead of {n_obs[100]}; the static repulsion terms grow with "
        "the obstacle count.)",
        f"- Fuzzy lookup vs `compute()` (target >= 100 x): x{speedup:.0f} per single call: "
        f"{verdict(speedup >= 100.0)}.",
        "- One-off costs not in the tick: compiling the fuzzy surface (above), and for `fcdapf_geo`"
        " one Dijkstra per distinct goal and known map (construction column), repeated only when a"
        " goal or a known map changes.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        sim_rtf = [sim_s / wall_s for _, _, sim_s, wall_s in sims]
        heads = [
            (
                "planner tick, 3 vehicles, 100 x 100 map ("
                + " / ".join(f"`{a}`" for a in small)
                + ")",
                "**" + " / ".join(f"{v:.2f}" for v in small.values()) + " ms**",
                "<= 1 ms",
            ),
            (
                "planner tick growth, N = 3 -> 300",
                " / ".join(f"x{v:.1f}" for v in growth.values()),
                "<= linear (x100)",
            ),
            (
                "planner tick, 1000 x 1000 map vs 100 x 100, N = 3",
                " / ".join(f"x{v:.2f}" for v in big.values()),
                "independent of map size",
            ),
            (
                "fuzzy lookup vs skfuzzy `compute()`",
                f"**{speedup:.0f}x** faster ({fz['lookup_us']:.0f} us vs "
                f"{fz['compute_us'] / 1e3:.1f} ms)",
                ">= 100x",
            ),
            (
                "offline simulation, point masses",
                f"{min(sim_rtf):.0f}-{max(sim_rtf):.0f}x real time",
                "-",
            ),
        ]
        write_page("planner", text, heads, cmd, facts)
    return 0


if __name__ == "__main__":
    sys.exit(main())

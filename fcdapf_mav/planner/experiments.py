"""Reproduce the paper's three experiments (sec. III, Fig. 7-9) offline, plus the U trap.

``python -m fcdapf_mav.planner.experiments`` flies every mission with every algorithm on kinematic
point-mass vehicles, writes one figure per mission into ``docs/figures/`` (FCD beside FCDAPF, and
the escape and geodesic variants), the potential maps of experiment 1 (Fig. 4 / Fig. 5 style), and
the results table ``docs/results.md``. Everything is deterministic: the same inputs give the same
file.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import platform
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fcdapf_mav.planner.algorithms.fcdapf_geo import FCDAPFGeo
from fcdapf_mav.planner.errors import PlannerError
from fcdapf_mav.planner.fleet_model import FleetModel
from fcdapf_mav.planner.fuzzy import FuzzySurface, default_surface
from fcdapf_mav.planner.metrics import RunMetrics, compute_metrics, lower_bound
from fcdapf_mav.planner.plotting import figure_potentials, figure_runs
from fcdapf_mav.planner.potential import potential_map
from fcdapf_mav.planner.scenario import Scenario, load_scenario
from fcdapf_mav.planner.sim import SimResult, simulate

logger = logging.getLogger(__name__)

EXPERIMENTS = ("exp1_static", "exp2_static4", "exp3_moving", "trap_u")
ALGORITHMS = ("fcd", "fcdapf", "fcd_escape", "fcdapf_geo")
SENSITIVITY = (
    ("k_moving", (0.1, 0.2, 0.5, 1.0)),
    ("k_vehicle", (0.1, 0.2, 0.4)),
    ("k_obstacle", (0.1, 0.2, 0.4)),
)
"""Potential constants varied one at a time (others at their defaults) for the sensitivity table."""


def with_potential(sc: Scenario, **changes: float) -> Scenario:
    """A copy of ``sc`` whose potential constants are changed."""
    pot = dataclasses.replace(sc.params.potential, **changes)
    return dataclasses.replace(sc, params=dataclasses.replace(sc.params, potential=pot))


def run_all(
    missions: Sequence[Path],
    algorithms: Sequence[str],
    surface: FuzzySurface,
    full_model: bool = False,
) -> dict[str, list[tuple[SimResult, RunMetrics]]]:
    """Fly every mission with every algorithm; ``{mission name: [(result, metrics), ...]}``.

    ``full_model`` flies the 12-state model + flight controller (:class:`FleetModel`) instead of
    the point masses, which also gives the energy.
    """
    out: dict[str, list[tuple[SimResult, RunMetrics]]] = {}
    for path in missions:
        sc = load_scenario(path)
        bound = lower_bound(sc)
        runs = []
        for alg in algorithms:
            model = FleetModel(sc.n) if full_model else None
            res = simulate(sc, alg, model=model, surface=surface)
            met = compute_metrics(res, bound)
            logger.info(
                "%s %s: formed=%s t=%.2f s", sc.name, alg, met.formed, met.time_to_formation_s
            )
            runs.append((res, met))
        out[sc.name] = runs
    return out


def sensitivity(
    path: Path, algorithms: Sequence[str], surface: FuzzySurface
) -> list[tuple[str, float, dict[str, RunMetrics]]]:
    """Vary each constant of :data:`SENSITIVITY` on one mission; rows ``(name, value, metrics)``."""
    base = load_scenario(path)
    bound = lower_bound(base)
    rows = []
    for name, values in SENSITIVITY:
        for value in values:
            sc = with_potential(base, **{name: value})
            mets = {
                alg: compute_metrics(simulate(sc, alg, surface=surface), bound)
                for alg in algorithms
            }
            rows.append((name, value, mets))
    return rows


def _fmt(x: float, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _paths(m: RunMetrics, names: Sequence[str]) -> str:
    return (
        " / ".join(f"{v:.0f}" for v in m.path_length_m)
        if len(names) > 1
        else f"{m.path_length_m[0]:.0f}"
    )


def full_model_table(runs: list[tuple[SimResult, RunMetrics]]) -> list[str]:
    """Markdown rows for the runs flown with the 12-state model (time, ratio, energy)."""
    lines = [
        "Full 12-state model + flight controller (`FleetModel`, 2 ms physics), same planner. The",
        "model's tracking lag and overshoot change where a vehicle meets a local minimum, so a run",
        "can form here and not with point masses, and fly closer to obstacles than its setpoints:",
        "",
        "| algorithm | formed | t form (s) | ratio | paths (m) | min v-v (m) | min obs (m) | "
        "coll | energy per vehicle (kJ) | energy total (kJ) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, m in runs:
        energy = m.energy_j if m.energy_j is not None else np.full(len(m.path_length_m), np.nan)
        lines.append(
            f"| `{m.algorithm}` | {'yes' if m.formed else 'no'} | "
            f"{_fmt(m.time_to_formation_s)} | {_fmt(m.ratio, 2)} | "
            + " / ".join(f"{v:.0f}" for v in m.path_length_m)
            + f" | {_fmt(m.min_vehicle_separation_m)} | {_fmt(m.min_obstacle_clearance_m, 2)} | "
            f"{m.vehicle_collisions + m.obstacle_collisions} | "
            + " / ".join(_fmt(e / 1000.0) for e in energy)
            + f" | {_fmt(float(np.sum(energy)) / 1000.0)} |"
        )
    lines += [
        "",
        "Energy is rotor shaft energy (sum of drag torque x speed, `docs/model.md`) from the start",
        "of the run until the formation is held; about 273 W per vehicle at hover.",
        "",
    ]
    return lines


def results_markdown(
    results: dict[str, list[tuple[SimResult, RunMetrics]]],
    sens: list[tuple[str, float, dict[str, RunMetrics]]] | None,
    sens_mission: str,
    figures: dict[str, str],
    full: dict[str, list[tuple[SimResult, RunMetrics]]] | None = None,
) -> str:
    """The text of ``docs/results.md``."""
    lines = [
        "# Results: FCD vs FCDAPF formation experiments (offline)",
        "",
        "Generated by `python -m fcdapf_mav.planner.experiments` (deterministic). Kinematic",
        "point-mass vehicles: cruise 5 m/s commanded, 12 m/s and 3 m/s^2 limits, planner at",
        "10 Hz, sim step 20 ms. Mission files: `missions/exp1_static.yaml`,",
        "`missions/exp2_static4.yaml`, `missions/exp3_moving.yaml` (the paper's experiments 1-3,",
        "coordinates in paper cells at 1 m/cell, obstacles of radius 6 cells inflated by 1.5 m,",
        "moving obstacle radius 3 cells at 2.5 m/s) and `missions/trap_u.yaml` (a U trap).",
        "Method details: `docs/planner.md`.",
        "",
        "Columns: **formed** = every vehicle within 1 m of its slot and below 0.3 m/s, held to",
        "the end (at least 1 s); **t form** = start of that final formed interval; **first** =",
        "first formed interval of at least 1 s; **bound** = lower bound on the time to formation",
        "(each vehicle on its shortest path around the inflated obstacles, visibility graph, at",
        "5 m/s with the 3 m/s^2 acceleration limit, rest to rest; moving obstacles and other",
        "vehicles ignored); **ratio** = t form / bound; **paths** = flown path per vehicle in the",
        "mission's vehicle order (m), with the shortest-path bounds below the table; **min v-v** =",
        "minimum centre distance between vehicles; **min obs** = minimum distance from a vehicle",
        "centre to a raw (not inflated) obstacle surface; **coll** = collision events",
        "(vehicle-vehicle < 1 m, vehicle-obstacle < 0.5 m); **esc** = local-minimum escapes",
        "started; **dv** = sum over vehicles of the integral of |acceleration| (m/s), a kinematic",
        "effort proxy. The point-mass model has no power model: energy is in the second table",
        "of each mission, flown with the 12-state model and the flight controller.",
        "",
    ]
    for mission, runs in results.items():
        sc = runs[0][0].scenario
        lines += [f"## {mission}", "", sc.description, ""]
        if mission in figures:
            lines += [f"![{mission}]({figures[mission]})", ""]
        lines += [
            "| algorithm | formed | t form (s) | first (s) | bound (s) | ratio | paths (m) | "
            "min v-v (m) | min obs (m) | coll | esc | dv (m/s) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for _, m in runs:
            esc = "-" if m.escapes is None else str(int(np.sum(m.escapes)))
            lines.append(
                f"| `{m.algorithm}` | {'yes' if m.formed else 'no'} | "
                f"{_fmt(m.time_to_formation_s)} | {_fmt(m.first_formation_s)} | "
                f"{_fmt(m.bound_s)} | {_fmt(m.ratio, 2)} | {_paths(m, sc.names)} | "
                f"{_fmt(m.min_vehicle_separation_m)} | {_fmt(m.min_obstacle_clearance_m, 2)} | "
                f"{m.vehicle_collisions + m.obstacle_collisions} | {esc} | "
                f"{_fmt(float(np.sum(m.delta_v_m_s)))} |"
            )
        m0 = runs[0][1]
        lines += [
            "",
            f"Vehicles: {', '.join(sc.names)}; shortest-path bounds "
            + " / ".join(f"{v:.1f}" for v in m0.shortest_path_m)
            + " m.",
            "",
        ]
        if not any(m.formed for _, m in runs if m.algorithm == "fcd"):
            stuck = [
                name
                for name, d in zip(sc.names, _final_dist(runs, "fcd"), strict=True)
                if d > sc.metrics.tolerance_m
            ]
            if stuck:
                lines += [
                    f"`fcd` did not form: {', '.join(stuck)} stopped in a local minimum of "
                    "the unweighted map (the baseline has no escape).",
                    "",
                ]
        if full and mission in full:
            lines += full_model_table(full[mission])
    lines += _findings(results)
    if sens:
        algs = list(sens[0][2])
        lines += [
            f"## Sensitivity ({sens_mission}): time to formation (s) when one constant changes",
            "",
            "| constant | value | " + " | ".join(f"`{a}`" for a in algs) + " |",
            "|---|---|" + "---|" * len(algs),
        ]
        for name, value, mets in sens:
            cells = [
                (_fmt(m.time_to_formation_s) if m.formed else "not formed")
                + ("" if m.vehicle_collisions + m.obstacle_collisions == 0 else " (collision)")
                for m in mets.values()
            ]
            lines.append(f"| {name} | {value:g} | " + " | ".join(cells) + " |")
        lines += [
            "",
            "Defaults: k_moving 0.5, k_vehicle 0.2, k_obstacle 0.2. The moving-obstacle "
            "experiment is sensitive to the constants: small changes alter which way a "
            "vehicle dodges.",
            "",
        ]
    lines += [
        "## Environment",
        "",
        f"Python {platform.python_version()}, NumPy {np.__version__}, on {platform.machine()}.",
        "",
    ]
    return "\n".join(lines)


DISCUSSION_BEGIN = "<!-- discussion: hand-written, kept when the file is regenerated -->"
DISCUSSION_END = "<!-- /discussion -->"


def _discussion(previous: str) -> str:
    """The hand-written discussion block of a previous ``results.md`` (markers included), or ''."""
    start = previous.find(DISCUSSION_BEGIN)
    end = previous.find(DISCUSSION_END)
    if start < 0 or end < start:
        return ""
    return previous[start : end + len(DISCUSSION_END)]


def _final_dist(runs: list[tuple[SimResult, RunMetrics]], alg: str) -> np.ndarray:
    for res, m in runs:
        if m.algorithm == alg:
            return np.linalg.norm(res.pos_ned_m[-1, :, :2] - res.goals_ne_m, axis=1)
    return np.zeros(0)


def _findings(results: dict[str, list[tuple[SimResult, RunMetrics]]]) -> list[str]:
    """Plain statements computed from the table (no interpretation beyond the numbers)."""
    lines = ["## What the numbers say", ""]
    paper = [k for k in results if k.startswith("exp")]
    for alg in ALGORITHMS:
        rows = [m for k in paper for _, m in results[k] if m.algorithm == alg]
        if not rows:
            continue
        formed = [m for m in rows if m.formed]
        coll = sum(m.vehicle_collisions + m.obstacle_collisions for m in rows)
        ratios = [m.ratio for m in formed]
        txt = f"- `{alg}` formed in {len(formed)} of {len(rows)} paper experiments"
        if ratios:
            txt += f", ratio to the bound {min(ratios):.2f}-{max(ratios):.2f}"
        txt += f", {coll} collision events."
        lines.append(txt)
    lines.append("")
    for k in paper:
        by = {m.algorithm: m for _, m in results[k]}
        if "fcd" in by and "fcdapf" in by:
            a, b = by["fcd"], by["fcdapf"]
            if a.formed and b.formed:
                faster = "FCDAPF" if b.time_to_formation_s < a.time_to_formation_s else "FCD"
                lines.append(
                    f"- {k}: FCD {a.time_to_formation_s:.1f} s, FCDAPF "
                    f"{b.time_to_formation_s:.1f} s: {faster} formed first."
                )
            elif b.formed:
                lines.append(
                    f"- {k}: FCD did not form, FCDAPF formed in {b.time_to_formation_s:.1f} s."
                )
            elif a.formed:
                lines.append(
                    f"- {k}: FCDAPF did not form, FCD formed in {a.time_to_formation_s:.1f} s."
                )
            else:
                lines.append(f"- {k}: neither FCD nor FCDAPF formed.")
        if (
            "fcd_escape" in by
            and "fcdapf" in by
            and by["fcd_escape"].formed
            and by["fcdapf"].formed
        ):
            lines.append(
                f"  With the same escape, the unweighted map (`fcd_escape`) took "
                f"{by['fcd_escape'].time_to_formation_s:.1f} s."
            )
    lines.append("")
    return lines


def potential_figure(sc: Scenario, out: Path, i: int = 0) -> Path:
    """Fig. 4 / Fig. 5 style maps of vehicle ``i`` at t = 0 (all vehicles at their starts)."""
    occ = sc.world.static_occupancy()
    others = np.delete(sc.starts_ne_m, i, axis=0)
    k_others = np.delete(sc.k_vehicle(), i)
    p = sc.params.potential
    fcd = potential_map(sc.world, occ, sc.goals_ne_m[i], p, weighted=False)
    apf = potential_map(
        sc.world, occ, sc.goals_ne_m[i], p, weighted=True, others_ne_m=others, k_others=k_others
    )
    geo = FCDAPFGeo(sc.world, sc.goals_ne_m, sc.params)
    g = geo.geodesic_field(i).astype(np.float64) * p.k_att / p.length_scale_m
    g = np.where(occ | ~np.isfinite(g), p.cap, g)
    maps = [
        (f"FCD (Fig. 4 reading): {sc.names[i]}", fcd),
        (f"FCDAPF (Fig. 5): {sc.names[i]}", apf),
        (f"fcdapf_geo attraction: {sc.names[i]}", g),
    ]
    return figure_potentials(sc, maps, out, p.cap, marks_ne_m=others)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m fcdapf_mav.planner.experiments", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--missions",
        type=Path,
        default=Path("missions"),
        help="folder with the mission YAML files (default: missions)",
    )
    parser.add_argument(
        "--docs",
        type=Path,
        default=Path("docs"),
        help="output folder for results.md and figures/ (default: docs)",
    )
    parser.add_argument(
        "--only", nargs="*", default=list(EXPERIMENTS), help="mission names to run (default: all)"
    )
    parser.add_argument("--algorithms", nargs="*", default=list(ALGORITHMS))
    parser.add_argument(
        "--no-sensitivity", action="store_true", help="skip the sensitivity table (faster)"
    )
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        surface = default_surface()
        missions = [args.missions / f"{name}.yaml" for name in args.only]
        results = run_all(missions, args.algorithms, surface)
        full = run_all(missions, args.algorithms, surface, full_model=True)
        fig_dir = args.docs / "figures"
        fig_dir.mkdir(parents=True, exist_ok=True)
        figures: dict[str, str] = {}
        for name, runs in results.items():
            order = [
                a
                for a in ("fcd", "fcdapf", "fcd_escape", "fcdapf_geo")
                if a in {r.algorithm for r, _ in runs}
            ]
            picked = [next(rm for rm in runs if rm[0].algorithm == a) for a in order]
            p = figure_runs(picked, fig_dir / f"{name}.png", name)
            figures[name] = f"figures/{p.name}"
        if "exp1_static" in results:
            potential_figure(results["exp1_static"][0][0].scenario, fig_dir / "potential_exp1.png")
            figures["potential"] = "figures/potential_exp1.png"
        sens_mission = "exp3_moving"
        sens = None
        if not args.no_sensitivity and sens_mission in args.only:
            sens = sensitivity(
                args.missions / f"{sens_mission}.yaml",
                [a for a in ("fcdapf", "fcdapf_geo") if a in args.algorithms],
                surface,
            )
        text = results_markdown(results, sens, sens_mission, figures, full)
        out = args.docs / "results.md"
        kept = _discussion(out.read_text(encoding="utf-8")) if out.exists() else ""
        if kept:
            text = text.replace("## Environment", kept + "\n\n## Environment", 1)
        out.write_text(text, encoding="utf-8")
    except (PlannerError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.docs / 'results.md'} and {len(figures)} figures in {fig_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The text of ``docs/results.md``: tables and sentences computed from the runs, nothing typed in.

Every number on the page is read from the runs or from the inputs that produced them (scenario,
planner and model parameters), and every sentence that states a result is chosen by the data (who
formed, who collided, who was first), so the page cannot drift from its tables. It is a pure
function of its inputs: no time, no machine path, no wall-clock duration; the environment footer
names only the versions that made it. The headline paragraph (:func:`in_short`) is also the
README's summary. Sentences that compare runs are in :mod:`fcdapf_mav.planner.results_prose`.
"""

from __future__ import annotations

import platform
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fcdapf_mav.planner.metrics import RunMetrics
from fcdapf_mav.planner.obstacles import CircleObstacle
from fcdapf_mav.planner.results_prose import (
    Run,
    clearance_notes,
    collisions,
    findings,
    fmt,
    in_short,
    not_formed_notes,
    plural,
    sensitivity_summary,
)
from fcdapf_mav.planner.scenario import Scenario

COMMAND = "python -m fcdapf_mav.planner.experiments --write docs/results.md --readme README.md"
"""The command that writes the committed page (and the README's summary)."""


@dataclass(frozen=True)
class Experiment:
    """One mission flown by every algorithm on both vehicle models."""

    name: str
    scenario: Scenario
    source: str
    """Mission file as the page names it (``missions/exp1_static.yaml``)."""
    point_mass: list[Run]
    full_model: list[Run]
    figure: str | None = None
    """Figure path relative to the page, if drawn."""


@dataclass(frozen=True)
class FullModelFacts:
    """What the page says about the 12-state model, read from the model that flew."""

    physics_dt_s: float
    hover_power_w: float


@dataclass(frozen=True)
class SensitivityRow:
    """One variation of one potential constant, flown by several algorithms (point masses)."""

    constant: str
    value: float
    metrics: dict[str, RunMetrics]


def _para(text: str) -> list[str]:
    return [*textwrap.wrap(text, width=100, break_on_hyphens=False), ""]


def _same(values: Sequence[float], unit: str, digits: int = 1) -> str:
    """``5 m/s`` when every mission uses the same value, else ``4-6 m/s (per mission)``."""
    lo, hi = min(values), max(values)
    if lo == hi:
        return f"{lo:.{digits}f} {unit}".rstrip()
    return f"{lo:.{digits}f}-{hi:.{digits}f} {unit} (per mission)"


def header(experiments: Sequence[Experiment], subset: str) -> list[str]:
    """Title and how the page was made."""
    lines = [
        "# Results: FCD vs FCDAPF formation experiments (offline)",
        "",
        "Generated whole, with its figures and the README's summary, by",
        "",
        "```",
        COMMAND,
        "```",
        "",
        "Do not edit it by hand. The runs are deterministic, so the same code gives the same page",
        "byte for byte (a test checks it). Method details: `docs/planner.md`.",
        "",
    ]
    if subset:
        lines += [f"**Partial page** ({subset}): not the committed one.", ""]
    return lines


def setup(experiments: Sequence[Experiment], facts: FullModelFacts | None) -> list[str]:
    """The two vehicle models, the missions and the table columns, from the inputs."""
    scs = [e.scenario for e in experiments]
    p = [sc.params for sc in scs]
    sim = [sc.sim for sc in scs]
    worlds = [sc.world for sc in scs]
    crit = [sc.metrics for sc in scs]
    lines = ["## Setup", ""]
    lines += _para(
        "Every mission is flown by every algorithm with the same planner on two vehicle models. "
        f"**Point masses**: kinematic vehicles commanded at "
        f"{_same([q.cruise_speed_m_s for q in p], 'm/s')} cruise, limited to "
        f"{_same([s.max_speed_m_s for s in sim], 'm/s')} and "
        f"{_same([s.max_accel_m_s2 for s in sim], 'm/s^2')}, position gain "
        f"{_same([s.kp_pos_1_s for s in sim], '1/s')}, integrated every "
        f"{_same([1e3 * s.dt_s for s in sim], 'ms', 0)}; planner at "
        f"{_same([1.0 / q.planner_period_s for q in p], 'Hz', 0)}."
        + (
            " **12-state model**: the paper's quadrotor model with the flight controller "
            f"(`FleetModel`, physics every {1e3 * facts.physics_dt_s:.0f} ms) tracking the same "
            "setpoints; its tracking lag and overshoot change where a vehicle meets a local "
            "minimum and how close it flies to an obstacle."
            if facts
            else ""
        )
    )
    lines.append("Missions:")
    lines.append("")
    for e in experiments:
        w = e.scenario.world
        statics = [o for o in w.static.obstacles if isinstance(o, CircleObstacle)]
        radius = ", ".join(f"{r:g}" for r in sorted({o.radius_m for o in statics}))
        parts = [f"{plural(len(statics), 'circular obstacle')} (radius {radius} m)"] * bool(statics)
        polys = len(w.static.obstacles) - len(statics)
        if polys:
            parts.append(plural(polys, "polygon obstacle"))
        for mo in w.moving.obstacles:
            parts.append(f"a moving obstacle (radius {mo.radius_m:g} m, {mo.speed_m_s:g} m/s)")
        lines.append(
            f"* `{e.source}` ({e.name}): {plural(e.scenario.n, 'vehicle')}; "
            + ", ".join(parts)
            + "."
        )
    lines.append("")
    lines += _para(
        f"Obstacles are inflated by the {_same([w.safety_radius_m for w in worlds], 'm')} safety "
        "radius for planning. Columns: **formed** = every vehicle within "
        f"{_same([c.tolerance_m for c in crit], 'm')} of its slot and below "
        f"{_same([c.settle_speed_m_s for c in crit], 'm/s')}, held to the end (at least "
        f"{_same([c.dwell_s for c in crit], 's')}); **t form** = start of that final formed "
        "interval; **first** = first formed interval held that long; **bound** = lower bound on "
        "the time to formation (each vehicle on its shortest path around the inflated obstacles, "
        "visibility graph, at the cruise speed with the acceleration limit, rest to rest, less "
        "the formation tolerance; moving obstacles and other vehicles ignored); **ratio** = "
        "t form / bound; **paths** = flown path per vehicle in the mission's vehicle order (m), "
        "with the shortest-path lengths below the table; **min v-v** = minimum centre distance "
        "between vehicles; **min obs** = minimum distance from a vehicle centre to a raw (not "
        "inflated) obstacle surface; **coll** = collision events (vehicle-vehicle closer than "
        f"{_same([2 * w.vehicle_radius_m for w in worlds], 'm')}, vehicle-obstacle closer than "
        f"{_same([w.vehicle_radius_m for w in worlds], 'm')}); **esc** = local-minimum escapes "
        "started; **dv** = sum over vehicles of the integral of |acceleration| (m/s), a kinematic "
        "effort proxy; **energy** (12-state model only) = rotor shaft energy (sum of drag torque "
        "x speed, `docs/model.md`) from the start of the run to its end (the formation held for "
        f"{_same([max(s.stop_hold_s, c.dwell_s) for s, c in zip(sim, crit, strict=True)], 's')}"
        ", or the time limit)"
        + (f", {facts.hover_power_w:.0f} W per vehicle at hover." if facts else ".")
    )
    return lines


def _paths(m: RunMetrics) -> str:
    return " / ".join(f"{v:.0f}" for v in m.path_length_m)


def point_mass_table(runs: Sequence[Run]) -> list[str]:
    """Markdown table of the point-mass runs."""
    lines = [
        "| algorithm | formed | t form (s) | first (s) | bound (s) | ratio | paths (m) | "
        "min v-v (m) | min obs (m) | coll | esc | dv (m/s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, m in runs:
        esc = "-" if m.escapes is None else str(int(np.sum(m.escapes)))
        lines.append(
            f"| `{m.algorithm}` | {'yes' if m.formed else 'no'} | "
            f"{fmt(m.settled_s)} | {fmt(m.first_formed_s)} | "
            f"{fmt(m.bound_s)} | {fmt(m.ratio, 2)} | {_paths(m)} | "
            f"{fmt(m.min_vehicle_separation_m)} | {fmt(m.min_obstacle_clearance_m, 2)} | "
            f"{collisions(m)} | {esc} | {fmt(float(np.sum(m.delta_v_m_s)))} |"
        )
    return lines


def full_model_table(runs: Sequence[Run]) -> list[str]:
    """Markdown table of the 12-state runs (time, ratio, separations, energy)."""
    lines = [
        "| algorithm | formed | t form (s) | first (s) | ratio | paths (m) | min v-v (m) | "
        "min obs (m) | coll | energy per vehicle (kJ) | energy total (kJ) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, m in runs:
        energy = m.energy_j if m.energy_j is not None else np.full(len(m.path_length_m), np.nan)
        lines.append(
            f"| `{m.algorithm}` | {'yes' if m.formed else 'no'} | {fmt(m.settled_s)} | "
            f"{fmt(m.first_formed_s)} | {fmt(m.ratio, 2)} | {_paths(m)} | "
            f"{fmt(m.min_vehicle_separation_m)} | {fmt(m.min_obstacle_clearance_m, 2)} | "
            f"{collisions(m)} | "
            + " / ".join(fmt(e / 1000.0) for e in energy)
            + f" | {fmt(float(np.sum(energy)) / 1000.0)} |"
        )
    return lines


def mission_section(e: Experiment) -> list[str]:
    """Everything the page says about one mission; depends on that mission's runs only."""
    sc = e.scenario
    lines = [f"## {e.name}", "", sc.description, ""]
    if e.figure:
        lines += [f"![{e.name}]({e.figure})", ""]
    models = [("Point masses", e.point_mass, point_mass_table)]
    if e.full_model:
        models.append(("12-state model + flight controller", e.full_model, full_model_table))
    for title, runs, table in models:
        lines += [f"### {title}", "", *table(runs), ""]
        if table is point_mass_table:
            m0 = runs[0][1]
            lines += [
                f"Vehicles: {', '.join(sc.names)}; shortest paths "
                + " / ".join(f"{v:.1f}" for v in m0.shortest_path_m)
                + " m.",
                "",
            ]
        notes = not_formed_notes(runs) + clearance_notes(runs)
        lines += [f"- {n}" for n in notes] + ([""] if notes else [])
    return lines


def sensitivity_section(mission: str, rows: Sequence[SensitivityRow], sc: Scenario) -> list[str]:
    """Sensitivity table (point masses) and what it shows."""
    algs = list(rows[0].metrics)
    lines = [
        f"## Sensitivity ({mission}, point masses): t form (s) when one constant changes",
        "",
        "| constant | value | " + " | ".join(f"`{a}`" for a in algs) + " |",
        "|---|---|" + "---|" * len(algs),
    ]
    for row in rows:
        cells = [
            (fmt(m.settled_s) if m.formed else "not formed")
            + ("" if collisions(m) == 0 else " (collision)")
            for m in row.metrics.values()
        ]
        lines.append(f"| {row.constant} | {row.value:g} | " + " | ".join(cells) + " |")
    lines.append("")
    pot = sc.params.potential
    names = dict.fromkeys(r.constant for r in rows)
    defaults = ", ".join(f"{name} {getattr(pot, name):g}" for name in names)
    lines += _para(
        f"Defaults (the mission's): {defaults}. "
        + sensitivity_summary([(r.constant, r.value, r.metrics) for r in rows])
    )
    return lines


def environment() -> list[str]:
    """The footer: versions that produced the page (no machine, no time)."""
    import matplotlib
    import numba
    import skfuzzy

    return [
        "## Environment",
        "",
        f"Python {platform.python_version()}, NumPy {np.__version__}, numba {numba.__version__}, "
        f"scikit-fuzzy {skfuzzy.__version__}, matplotlib {matplotlib.__version__}.",
    ]


def page(
    experiments: Sequence[Experiment],
    facts: FullModelFacts | None,
    sensitivity: tuple[str, Sequence[SensitivityRow]] | None,
    subset: str = "",
) -> str:
    """The whole page."""
    lines = header(experiments, subset)
    lines += ["## In short", "", *in_short(models(experiments)), ""]
    lines += setup(experiments, facts)
    for e in experiments:
        lines += mission_section(e)
    lines += findings(models(experiments))
    if sensitivity:
        mission, rows = sensitivity
        sc = next(e.scenario for e in experiments if e.name == mission)
        lines += sensitivity_section(mission, rows, sc)
    lines += [
        "## Caveats",
        "",
        *_para(
            "Obstacle sizes, speeds, potential constants and fuzzy rules are our own (the paper "
            "gives none); each cell of a table is one deterministic run"
            + (
                ", and the sensitivity table shows how much one changed constant can move a result."
                if sensitivity
                else "."
            )
        ),
    ]
    lines += environment()
    return "\n".join(lines) + "\n"


def models(experiments: Sequence[Experiment]) -> dict[str, dict[str, list[Run]]]:
    """``{model label: {mission: runs}}`` for the models that were flown."""
    out = {"point masses": {e.name: e.point_mass for e in experiments}}
    if all(e.full_model for e in experiments):
        out["the 12-state model"] = {e.name: e.full_model for e in experiments}
    return out

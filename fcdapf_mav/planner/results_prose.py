"""Sentences of ``docs/results.md`` that state results, each chosen and filled in by the data.

A sentence here never carries a typed-in number or verdict: who formed, who was first, who
collided and how close anyone came are computed from the runs, and the wording follows (a
statement that would be false for the data is not written). The page layout is in
:mod:`fcdapf_mav.planner.results_page`.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence

import numpy as np

from fcdapf_mav.planner.algorithms import VehicleStatus
from fcdapf_mav.planner.metrics import RunMetrics
from fcdapf_mav.planner.sim import SimResult

Run = tuple[SimResult, RunMetrics]
Models = Mapping[str, Mapping[str, Sequence[Run]]]
"""``{model label: {mission name: runs}}``, every mission flown by the same algorithms."""

PAPER = ("exp1_static", "exp2_static4", "exp3_moving")
"""The paper's experiments (sec. III, Fig. 7-9); other missions are ours."""

_STATUS_WORDS = {
    VehicleStatus.LOCAL_MINIMUM: "stopped in a local minimum",
    VehicleStatus.ESCAPING: "was still escaping a local minimum",
    VehicleStatus.EN_ROUTE: "was still en route",
    VehicleStatus.AT_GOAL: "was at its goal but not settled",
}


def fmt(x: float | None, digits: int = 1) -> str:
    """``x`` with ``digits`` decimals, ``-`` for none or not finite."""
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def span(values: Sequence[float], digits: int = 1) -> str:
    """``lo-hi`` of ``values`` (one number when they agree at that precision)."""
    lo, hi = fmt(min(values), digits), fmt(max(values), digits)
    return lo if lo == hi else f"{lo}-{hi}"


def plural(n: int, word: str) -> str:
    """``1 collision event``, ``2 collision events``."""
    return f"{n} {word}" + ("" if n == 1 else "s")


def collisions(m: RunMetrics) -> int:
    """Collision events of a run, vehicle-vehicle and vehicle-obstacle."""
    return m.vehicle_collisions + m.obstacle_collisions


def by_alg(runs: Sequence[Run]) -> dict[str, RunMetrics]:
    """Metrics of each algorithm of one mission."""
    return {m.algorithm: m for _, m in runs}


def _join(items: Sequence[str]) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _para(text: str) -> list[str]:
    return [*textwrap.wrap(text, width=100, break_on_hyphens=False), ""]


def _is_static(runs: Sequence[Run]) -> bool:
    return len(runs[0][0].scenario.world.moving) == 0


def _where(keys: Sequence[str], missions: Mapping[str, Sequence[Run]]) -> str:
    """A readable name for a set of paper experiments (``both static experiments``)."""
    paper = [k for k in PAPER if k in missions]
    static = [k for k in paper if _is_static(missions[k])]
    moving = [k for k in paper if k not in static]
    ks = set(keys)
    if ks == set(paper) and len(paper) > 1:
        return (
            "both paper experiments" if len(paper) == 2 else f"all {len(paper)} paper experiments"
        )
    if ks == set(static) and len(static) > 1:
        return "both static experiments" if len(static) == 2 else "every static experiment"
    if ks == set(static):
        return "the static experiment"
    if ks == set(moving) and len(moving) == 1:
        return "the moving-obstacle experiment"
    return _join([k for k in paper if k in ks])


def _stuck(res: SimResult, m: RunMetrics) -> list[tuple[str, str]]:
    """``(vehicle, what it was doing)`` for each vehicle away from its slot at the end."""
    sc = res.scenario
    dist = np.linalg.norm(res.pos_ned_m[-1, :, :2] - res.goals_ne_m, axis=1)
    return [
        (name, _STATUS_WORDS.get(VehicleStatus(int(res.status[-1, i])), "stopped"))
        for i, name in enumerate(sc.names)
        if dist[i] > sc.metrics.tolerance_m
    ]


def not_formed_notes(runs: Sequence[Run]) -> list[str]:
    """One note per run that did not form: which vehicles were where, and why if known."""
    notes = []
    for res, m in runs:
        if m.formed:
            continue
        stuck = _stuck(res, m)
        what = "; ".join(f"{name} {doing}" for name, doing in stuck) or "every vehicle at its slot"
        escape = f" (`{m.algorithm}` has no escape)" if m.escapes is None and stuck else ""
        notes.append(f"`{m.algorithm}` did not form in {m.sim_time_s:.0f} s: {what}{escape}.")
    return notes


def clearance_notes(runs: Sequence[Run]) -> list[str]:
    """One note per run that came inside the safety radius of an obstacle or collided."""
    world = runs[0][0].scenario.world
    notes = []
    for _, m in runs:
        d = m.min_obstacle_clearance_m
        if not (d < world.safety_radius_m or collisions(m)):
            continue
        txt = (
            f"`{m.algorithm}` flew {d:.2f} m from an obstacle surface, inside the "
            f"{world.safety_radius_m:g} m safety radius"
        )
        if m.obstacle_collisions:
            txt += (
                f": {plural(m.obstacle_collisions, 'collision event')}, closer than the "
                f"{world.vehicle_radius_m:g} m vehicle radius"
            )
        if m.vehicle_collisions:
            txt += (
                f"; {plural(m.vehicle_collisions, 'vehicle-vehicle contact')} "
                f"(min v-v {m.min_vehicle_separation_m:.1f} m)"
            )
        notes.append(txt + ".")
    return notes


def _formed_clause(
    name: str,
    runs: Mapping[str, RunMetrics],
    alg: str,
    paper: Sequence[str],
    missions: Mapping[str, Sequence[Run]],
) -> str:
    """``FCDAPF forms in both static experiments`` / ``does not form in ... (stopped in a local
    minimum)``, from which paper experiments ``alg`` formed in."""
    formed = [k for k in paper if runs[k].formed]
    missed = [k for k in paper if not runs[k].formed]
    if not missed:
        return f"{name} forms in {_where(paper, missions)}"
    if not formed:
        return f"{name} forms in none of the paper experiments"
    local = all(
        doing == _STATUS_WORDS[VehicleStatus.LOCAL_MINIMUM]
        for k in missed
        for res, m in missions[k]
        if m.algorithm == alg
        for _, doing in _stuck(res, m)
    )
    fails = "stalls in a local minimum" if local else "fails to form"
    return f"{name} {fails} in {_where(missed, missions)} and forms only in " + _where(
        formed, missions
    )


def _model_sentences(label: str, missions: Mapping[str, Sequence[Run]]) -> str:
    """The headline about one vehicle model: FCD vs FCDAPF, collisions, the closest to the bound."""
    paper = [k for k in PAPER if k in missions]
    if not paper:
        return ""
    fcd = {k: by_alg(missions[k]).get("fcd") for k in paper}
    apf = {k: by_alg(missions[k]).get("fcdapf") for k in paper}
    out = [f"With {label},"]
    if all(fcd.values()) and all(apf.values()):
        parts = [
            _formed_clause(name, runs, alg, paper, missions)
            for name, runs, alg in (("plain FCD", fcd, "fcd"), ("FCDAPF", apf, "fcdapf"))
        ]
        tail = parts[1].removeprefix("FCDAPF")
        if parts[0].removeprefix("plain FCD") == tail:  # the same for both: say it once
            tail = (
                tail.replace(" forms in", " both form in", 1)
                .replace(" stalls", " both stall", 1)
                .replace(" fails", " both fail", 1)
                .replace(" forms only", " form only", 1)
            )
            parts = ["plain FCD and FCDAPF" + tail]
        out.append("; ".join(parts) + ".")
        both = [k for k in paper if fcd[k].formed and apf[k].formed]
        fcd_first = [k for k in both if fcd[k].settled_s < apf[k].settled_s]
        apf_first = [k for k in both if k not in fcd_first]
        firsts = []
        for who, keys in (("FCD", fcd_first), ("FCDAPF", apf_first)):
            if keys:
                times = ", ".join(
                    f"{k} {fcd[k].settled_s:.1f} vs {apf[k].settled_s:.1f} s" for k in keys
                )
                firsts.append(
                    f"{who} is first in {_where(keys, missions)} (FCD vs FCDAPF: {times})"
                )
        if firsts:
            out.append("Where both form, " + "; ".join(firsts) + ".")
        holds = [k for k in paper if apf[k].formed and (not fcd[k].formed or k in apf_first)]
        out.append(
            f"The paper's claim that FCDAPF forms faster than FCD holds in {len(holds)} of "
            f"{plural(len(paper), 'paper experiment')}."
        )
    coll: dict[str, list[tuple[str, RunMetrics]]] = {}
    for k, runs in missions.items():
        for _, m in runs:
            if collisions(m):
                coll.setdefault(m.algorithm, []).append((k, m))
    if coll:
        groups: dict[tuple[str, ...], list[str]] = {}
        for alg, hits in coll.items():
            groups.setdefault(tuple(k for k, _ in hits), []).append(alg)
        said = []
        for keys, algs in groups.items():
            closest = min(m.min_obstacle_clearance_m for a in algs for _, m in coll[a])
            verb = "collides" if len(algs) == 1 else "collide"
            said.append(
                f"{_join([f'`{a}`' for a in algs])} {verb} in {_join(list(keys))} (down to "
                f"{closest:.2f} m from an obstacle surface)"
            )
        out.append(_join(said) + "; no other algorithm collides.")
    else:
        out.append("No algorithm collides.")
    best = {}
    for k in paper:
        formed = [m for _, m in missions[k] if m.formed]
        if formed:
            best[k] = min(formed, key=lambda m: m.ratio)
    geo = [k for k, m in best.items() if m.algorithm == "fcdapf_geo"]
    if geo:
        out.append(
            f"The geodesic variant `fcdapf_geo` is closest to the lower bound in "
            f"{_where(geo, missions)} (ratio {span([best[k].ratio for k in geo], 2)})."
        )
    return " ".join(out)


def in_short(models: Models) -> list[str]:
    """The headline paragraphs, one per vehicle model (also the README's summary)."""
    lines: list[str] = []
    for label, missions in models.items():
        text = _model_sentences(label, missions)
        if text:
            lines += _para(text)
    return lines[:-1] if lines else lines


def _algorithm_lines(missions: Mapping[str, Sequence[Run]], algs: Sequence[str]) -> list[str]:
    paper = [k for k in PAPER if k in missions]
    lines = []
    for alg in algs:
        rows = [by_alg(missions[k])[alg] for k in paper if alg in by_alg(missions[k])]
        if not rows:
            continue
        formed = [m for m in rows if m.formed]
        txt = f"- `{alg}` formed in {len(formed)} of {plural(len(rows), 'paper experiment')}"
        if formed:
            txt += f", ratio to the bound {span([m.ratio for m in formed], 2)}"
        txt += (
            f", {plural(sum(collisions(m) for m in rows), 'collision event')}, closest to an "
            f"obstacle surface {min(m.min_obstacle_clearance_m for m in rows):.2f} m."
        )
        lines.append(txt)
    return lines


def _comparison_lines(missions: Mapping[str, Sequence[Run]]) -> list[str]:
    lines = []
    for k in [k for k in PAPER if k in missions]:
        by = by_alg(missions[k])
        if "fcd" not in by or "fcdapf" not in by:
            continue
        a, b = by["fcd"], by["fcdapf"]
        if a.formed and b.formed:
            faster = "FCDAPF" if b.settled_s < a.settled_s else "FCD"
            txt = f"- {k}: FCD {a.settled_s:.1f} s, FCDAPF {b.settled_s:.1f} s: {faster} first."
        elif b.formed:
            txt = f"- {k}: FCD did not form, FCDAPF formed in {b.settled_s:.1f} s."
        elif a.formed:
            txt = f"- {k}: FCDAPF did not form, FCD formed in {a.settled_s:.1f} s."
        else:
            txt = f"- {k}: neither FCD nor FCDAPF formed."
        esc = by.get("fcd_escape")
        if esc is not None:
            txt += " With FCDAPF's escape on the unweighted map, `fcd_escape` " + (
                f"formed in {esc.settled_s:.1f} s." if esc.formed else "did not form."
            )
        lines.append(txt)
    return lines


def _other_lines(missions: Mapping[str, Sequence[Run]]) -> list[str]:
    lines = []
    for k, runs in missions.items():
        if k in PAPER:
            continue
        for res, m in runs:
            if m.formed:
                esc = "" if m.escapes is None else f", {plural(int(np.sum(m.escapes)), 'escape')}"
                lines.append(
                    f"- {k}: `{m.algorithm}` formed in {m.settled_s:.1f} s "
                    f"({m.ratio:.2f} x the bound; flew {_paths_vs(m)}{esc})."
                )
            else:
                stuck = "; ".join(f"{name} {doing}" for name, doing in _stuck(res, m))
                lines.append(f"- {k}: `{m.algorithm}` did not form ({stuck or 'not settled'}).")
    return lines


def _paths_vs(m: RunMetrics) -> str:
    return " / ".join(
        f"{p:.0f} m, shortest path {s:.0f} m"
        for p, s in zip(m.path_length_m, m.shortest_path_m, strict=True)
    )


def _model_change_lines(models: Models) -> list[str]:
    """Where the two vehicle models disagree on formed / not formed."""
    labels = list(models)
    if len(labels) != 2:
        return []
    a, b = (models[x] for x in labels)
    lines = []
    for k in [k for k in a if k in b]:
        ma, mb = by_alg(a[k]), by_alg(b[k])
        for alg in ma:
            if alg in mb and ma[alg].formed != mb[alg].formed:
                yes, no = (labels[1], labels[0]) if mb[alg].formed else (labels[0], labels[1])
                lines.append(f"- {k}: `{alg}` forms with {yes} but not with {no}.")
    return lines


def findings(models: Models) -> list[str]:
    """The section ``What the numbers say``, for every vehicle model flown."""
    lines = ["## What the numbers say", ""]
    for label, missions in models.items():
        algs = list(dict.fromkeys(m.algorithm for runs in missions.values() for _, m in runs))
        lines += [f"### With {label}", ""]
        lines += [*_algorithm_lines(missions, algs), ""]
        comp = _comparison_lines(missions)
        lines += comp + ([""] if comp else [])
        other = _other_lines(missions)
        lines += other + ([""] if other else [])
    change = _model_change_lines(models)
    if change:
        lines += ["### Where the two models disagree", "", *change, ""]
    return lines


def sensitivity_summary(rows: Sequence[tuple[str, float, Mapping[str, RunMetrics]]]) -> str:
    """One sentence per algorithm over all variations: formed times, misses, collisions."""
    algs = list(rows[0][2])
    parts = []
    for alg in algs:
        ms = [r[2][alg] for r in rows]
        formed = [m.settled_s for m in ms if m.formed]
        missed = len(ms) - len(formed)
        hit = sum(1 for m in ms if collisions(m))
        txt = f"`{alg}` forms in {span(formed)} s" if formed else f"`{alg}` never forms"
        txt += f" ({missed} not formed" if missed else " (every variation formed"
        txt += f", {hit} with a collision)" if hit else ", none with a collision)"
        parts.append(txt)
    return f"Across these {len(rows)} variations " + "; ".join(parts) + "."

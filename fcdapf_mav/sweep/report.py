"""``fcdapf-sweep report DIR``: ``docs/sweep.md`` and its figures, generated whole from the Parquet.

Every number in the page is computed here from the runs table (``store.read_runs``) and the
manifest; nothing is typed by hand, so the page regenerates byte for byte from the same folder.
Success = formed (settled at the end, ``planner.metrics``) with no collision. Ratios are the
settled time over the scenario's lower bound. The paper's claims are tested on *paired* runs (the
same scenario flown by both algorithms): a sign test on times and path lengths, an exact McNemar
test on success; a claim is *supported* when the difference goes the paper's way with p < 0.05,
*contradicted* when it goes the other way with p < 0.05, else *not shown*.

MAVLink runs (``sweep/mavlink.py``) are compared with their offline 12-state twins, pair by pair
(same scenario and algorithm): agreement on formed (confusion counts), the first-formed time
difference ``(MAVLink - twin) / twin`` where both formed, and every pair that disagrees on formed
or on a collision, or whose MAVLink run failed, with the reason when the data tells it (the
planning rate, when the 12-state model flown at the ground station's rate sides with MAVLink; a
formation reached late against the time limit; the failing side's failure mode).
"""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from fcdapf_mav.sweep.stats import ecdf, mcnemar, sign_test, wilson_interval
from fcdapf_mav.sweep.store import read_manifest, read_runs

MODES = ("trapped", "collision", "timeout")
DENSITY_BINS = (0.0, 0.05, 0.10, 0.15, 0.20, 1.0)
SIZE_BINS = (1, 3, 5, 8, 13, 100)
"""Formation-size bins: ``lo < n_vehicles <= hi``."""
ALPHA = 0.05
LATE_SHARE = 0.8
"""A formation reached after this share of the run's time limit counts as "late": the other side
may simply not have had the time."""
MAX_LISTED = 40
"""Disagreeing MAVLink pairs listed in full; the rest are counted."""


class Runs:
    """Columns of the ``status == "ok"`` runs as NumPy arrays, plus the error count."""

    def __init__(self, out_dir: Path) -> None:
        table = read_runs(out_dir)
        status = np.array(table.column("status").to_pylist())
        self.n_errors = int(np.sum(status != "ok"))
        self.errors_by_alg: dict[str, int] = {}
        self.error_rows: list[dict[str, Any]] = []
        """Every row whose run failed (``status != "ok"``), as a dict."""
        algs_all = table.column("algorithm").to_pylist()
        for k, (a, s) in enumerate(zip(algs_all, status, strict=True)):
            if s != "ok":
                self.errors_by_alg[a] = self.errors_by_alg.get(a, 0) + 1
                self.error_rows.append(table.slice(k, 1).to_pylist()[0])
        ok = table.filter(np.asarray(status == "ok"))
        self.cols: dict[str, np.ndarray] = {}
        for name in ok.column_names:
            if name in ("path_length_m", "shortest_path_m"):
                continue
            col = ok.column(name)
            self.cols[name] = np.array(col.to_pylist(), dtype=object)
            if col.type in ("double", "int64"):
                self.cols[name] = np.array(
                    [math.nan if v is None else v for v in col.to_pylist()], dtype=np.float64
                )
            elif col.type == "bool":
                self.cols[name] = np.array(col.to_pylist(), dtype=bool)
        self.n = ok.num_rows

    def __getitem__(self, name: str) -> np.ndarray:
        return self.cols[name]

    def algorithms(self, model: str) -> list[str]:
        """Algorithms flown on ``model``, in a fixed order (paper's first)."""
        order = ["fcd", "fcdapf", "fcd_escape", "fcdapf_geo"]
        present = set(self["algorithm"][self["model"] == model])
        return [a for a in order if a in present] + sorted(present - set(order))

    def select(self, model: str, algorithm: str) -> np.ndarray:
        return (self["model"] == model) & (self["algorithm"] == algorithm)

    def paired(self, model: str, a: str, b: str, column: str) -> tuple[np.ndarray, np.ndarray]:
        """Values of ``column`` for ``a`` and ``b`` on the scenarios both flew on ``model``."""
        ia = {s: k for k, s in enumerate(self["scenario_id"]) if self.select(model, a)[k]}
        ib = {s: k for k, s in enumerate(self["scenario_id"]) if self.select(model, b)[k]}
        common = sorted(set(ia) & set(ib))
        col = self[column]
        return col[[ia[s] for s in common]], col[[ib[s] for s in common]]


def _fmt(x: float, nd: int = 2) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return "∞" if math.isinf(x) else f"{x:.{nd}f}"


def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{100 * x:.1f} %"


def headline(runs: Runs, model: str) -> list[str]:
    """The per-algorithm table of one vehicle model."""
    lines = [
        "| algorithm | runs | success (95 % CI) | median ratio | p90 ratio | collisions / run "
        "| runs with collision | trapped | timeout | errors |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for a in runs.algorithms(model):
        m = runs.select(model, a)
        n = int(m.sum())
        succ = int(runs["success"][m].sum())
        lo, hi = wilson_interval(succ, n)
        ratio = np.where(runs["formed"][m], runs["ratio"][m], np.inf)
        coll = runs["vehicle_collisions"][m] + runs["obstacle_collisions"][m]
        mode = runs["failure_mode"][m]
        lines.append(
            f"| `{a}` | {n} | {_pct(succ / n)} ({_pct(lo)} – {_pct(hi)}) | "
            f"{_fmt(_quantile(ratio, 0.5))} | {_fmt(_quantile(ratio, 0.9))} | "
            f"{_fmt(float(coll.mean()), 3)} | {_pct(float(np.mean(coll > 0)))} | "
            f"{_pct(float(np.mean(mode == 'trapped')))} | "
            f"{_pct(float(np.mean(mode == 'timeout')))} | {runs.errors_by_alg.get(a, 0)} |"
        )
    return lines


def _quantile(x: np.ndarray, q: float) -> float:
    """Quantile without interpolation (an order statistic), so ``inf`` entries stay meaningful."""
    return float(np.quantile(x, q, method="inverted_cdf")) if x.size else math.nan


def _bin_labels(edges: tuple[float, ...], integer: bool) -> list[str]:
    if integer:
        return [f"{int(lo) + 1}-{int(hi)}" for lo, hi in itertools.pairwise(edges)]
    return [f"{lo:.2f}-{hi:.2f}" for lo, hi in itertools.pairwise(edges)]


def failure_table(runs: Runs, model: str, column: str, edges: tuple[float, ...]) -> list[str]:
    """Failure share (and the dominant mode) per bin of ``column``, per algorithm."""
    integer = column == "n_vehicles"
    labels = _bin_labels(edges, integer)
    x = runs[column]
    idx = np.digitize(x, edges[1:-1], right=integer)
    head = "| algorithm | " + " | ".join(labels) + " |"
    lines = [head, "|---|" + "---|" * len(labels)]
    counts = [int(np.sum((idx == k) & (runs["model"] == model))) for k in range(len(labels))]
    lines.append("| runs per bin | " + " | ".join(str(c) for c in counts) + " |")
    for a in runs.algorithms(model):
        m = runs.select(model, a)
        cells = []
        for k in range(len(labels)):
            sel = m & (idx == k)
            if not sel.any():
                cells.append("-")
                continue
            modes = runs["failure_mode"][sel]
            fail = float(np.mean(modes != "none"))
            top = max(MODES, key=lambda md: int(np.sum(modes == md)))
            cells.append(_pct(fail) + (f" ({top})" if fail > 0 else ""))
        lines.append(f"| `{a}` | " + " | ".join(cells) + " |")
    return lines


def _verdict(res: Any, paper_way_is_a: bool) -> str:
    if res.n_pairs == 0 or math.isnan(res.p_value):
        return "not shown (no untied pairs)"
    a_wins = res.a_smaller > res.b_smaller
    if res.p_value < ALPHA:
        return "**supported**" if a_wins == paper_way_is_a else "**contradicted**"
    return "not shown"


def claims(runs: Runs) -> list[str]:
    """The paper's claims, each tested on paired runs (module doc)."""
    out: list[str] = []
    pm = "point_mass"
    algs = runs.algorithms(pm)
    if not {"fcd", "fcdapf"} <= set(algs):
        return ["(the sweep did not fly both `fcd` and `fcdapf`: no claim can be tested)"]
    sa, sb = runs.paired(pm, "fcdapf", "fcd", "success")
    r = mcnemar(sa, sb)
    out.append(
        f'* **"The merger of fuzzy and cell decomposition is not able to form an optimum '
        f'formation ... overcome by adding potential field"** (abstract): FCDAPF succeeds more '
        f"often than FCD. Of {r.n_pairs} paired scenarios, FCDAPF alone succeeded in "
        f"{r.a_smaller}, FCD alone in {r.b_smaller} (exact McNemar p = {r.p_value:.2g}): "
        f"{_verdict(r, True)}."
    )
    ta, tb = runs.paired(pm, "fcdapf", "fcd", "settled_s")
    r = sign_test(ta, tb)
    out.append(
        f'* **"Multi quadrotors can quickly make a formation"** (abstract, conclusions): where '
        f"both formed ({r.n_pairs} scenarios), FCDAPF settled first in {r.a_smaller}, FCD in "
        f"{r.b_smaller}; median difference FCDAPF - FCD {_fmt(r.median_difference, 1)} s (sign "
        f"test p = {r.p_value:.2g}): {_verdict(r, True)}."
    )
    pa_, pb_ = runs.paired(pm, "fcdapf", "fcd", "path_ratio")
    fa, fb = runs.paired(pm, "fcdapf", "fcd", "formed")
    both = fa & fb
    r = sign_test(pa_[both], pb_[both])
    out.append(
        f'* **"... find the shortest path"** (abstract): where both formed, FCDAPF flew the '
        f"shorter total path in {r.a_smaller} of {r.n_pairs} scenarios, FCD in {r.b_smaller}; "
        f"median path / shortest-path bound: FCDAPF {_fmt(float(np.median(pa_[both])))} vs FCD "
        f"{_fmt(float(np.median(pb_[both])))} (p = {r.p_value:.2g}): {_verdict(r, True)}."
        if both.any()
        else '* **"... find the shortest path"**: no scenario where both formed.'
    )
    m = runs.select(pm, "fcdapf")
    coll = (runs["vehicle_collisions"][m] + runs["obstacle_collisions"][m]) > 0
    lo, hi = wilson_interval(int(coll.sum()), int(m.sum()))
    verdict = "**supported**" if hi < 0.01 else "**contradicted**" if lo > 0.01 else "not shown"
    out.append(
        f'* **"... because they can avoid various obstacles"** (abstract): FCDAPF runs with a '
        f"collision: {_pct(float(coll.mean()))} (95 % CI {_pct(lo)} – {_pct(hi)}); supported if "
        f"the upper bound is below 1 %, contradicted if the lower one is above: {verdict}."
    )
    fm = "fleet_model"
    if {"fcd", "fcdapf"} <= set(runs.algorithms(fm)):
        ea, eb = runs.paired(fm, "fcdapf", "fcd", "energy_total_j")
        fa, fb = runs.paired(fm, "fcdapf", "fcd", "formed")
        both = fa & fb
        r = sign_test(ea[both], eb[both])
        out.append(
            f'* **"The longer time ... the more energy they use"** (abstract; FCDAPF should save '
            f"energy), 12-state model: where both formed ({r.n_pairs} scenarios) FCDAPF used less "
            f"rotor energy in {r.a_smaller}, FCD in {r.b_smaller}; median difference "
            f"{_fmt(r.median_difference / 1000.0, 2)} kJ (p = {r.p_value:.2g}): "
            f"{_verdict(r, True)}."
        )
    if "fcd_escape" in algs:
        ta, tb = runs.paired(pm, "fcdapf", "fcd_escape", "settled_s")
        r = sign_test(ta, tb)
        out.append(
            f"* *Beyond the paper*: the potential weights alone (FCDAPF vs `fcd_escape`, same "
            f"escape): FCDAPF settled first in {r.a_smaller} of {r.n_pairs} paired formed runs, "
            f"`fcd_escape` in {r.b_smaller}; median difference {_fmt(r.median_difference, 1)} s "
            f"(p = {r.p_value:.2g}): the weights make formation faster: {_verdict(r, True)}."
        )
    return out


def _time_limit_s(sim: dict[str, Any], bound_s: float) -> float:
    """A run's time limit (s): ``spec.SimPolicy.t_max_for`` from the manifest's ``sim``."""
    return min(sim["t_max_s"], sim["t_max_per_bound"] * bound_s + sim["t_max_margin_s"])


def _mavlink_pairs(runs: Runs) -> list[tuple[str, str, int, int]]:
    """``(scenario_id, algorithm, MAVLink row, twin row)`` of every MAVLink run (ok) whose
    offline 12-state twin is there (ok), by scenario then algorithm."""
    twins = {
        (runs["scenario_id"][k], runs["algorithm"][k]): k
        for k in np.flatnonzero(runs["model"] == "fleet_model")
    }
    out = []
    for k in np.flatnonzero(runs["model"] == "mavlink"):
        key = (runs["scenario_id"][k], runs["algorithm"][k])
        if key in twins:
            out.append((*key, int(k), twins[key]))
    return sorted(out)


def _abs_pct(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``|a - b| / b`` in per cent, where both are finite."""
    ok = np.isfinite(a) & np.isfinite(b) & (b > 0)
    return 100.0 * np.abs(a[ok] - b[ok]) / b[ok]


def _disagreement(runs: Runs, m: int, o: int, sim: dict[str, Any]) -> str | None:
    """Why MAVLink row ``m`` and its twin ``o`` disagree (module doc); None if they agree on
    formed and on a collision."""
    formed_m, formed_o = bool(runs["formed"][m]), bool(runs["formed"][o])
    coll = [int(runs["vehicle_collisions"][k] + runs["obstacle_collisions"][k]) for k in (m, o)]
    if formed_m == formed_o and (coll[0] > 0) == (coll[1] > 0):
        return None
    if formed_m != formed_o:
        side, other = ("MAVLink", "12-state") if formed_m else ("12-state", "MAVLink")
        k_formed, k_not = (m, o) if formed_m else (o, m)
        head = f"formed on {side} only"
        mode = runs["failure_mode"][k_not]
        trapped = int(runs["trapped_vehicles"][k_not])
        why = [f"{other}: {mode}" + (f" ({trapped} trapped)" if trapped else "")]
        if bool(runs["rate_twin_formed"][m]) == formed_m:
            why.insert(0, "the planning rate (12-state @ 20 Hz sides with MAVLink)")
        limit = _time_limit_s(sim, float(runs["bound_s"][k_formed]))
        at = float(runs["settled_s"][k_formed])
        if at >= LATE_SHARE * limit:
            why.append(f"formed late, at {at:.1f} s of the {limit:.0f} s limit")
        return f"{head}: " + "; ".join(why)
    side = "MAVLink" if coll[0] else "12-state"
    k = m if coll[0] else o
    clear, sep = runs["min_obstacle_clearance_m"][k], runs["min_vehicle_separation_m"][k]
    rate = runs["rate_twin_collisions"][m]
    told = (
        "; the planning rate (12-state @ 20 Hz sides with MAVLink)"
        if np.isfinite(rate) and (rate > 0) == (coll[0] > 0)
        else ""
    )
    return (
        f"collision on {side} only ({int(runs['vehicle_collisions'][k])} between vehicles, "
        f"{int(runs['obstacle_collisions'][k])} with obstacles; closest {_fmt(clear)} m to an "
        f"obstacle, {_fmt(sep)} m between vehicles){told}"
    )


def mavlink_section(runs: Runs, sim: dict[str, Any]) -> list[str]:
    """MAVLink runs against their offline 12-state twins (module doc); empty without any."""
    errors = [r for r in runs.error_rows if r["model"] == "mavlink"]
    pairs = _mavlink_pairs(runs)
    if not pairs and not errors:
        return []
    algs = runs.algorithms("mavlink")
    algs += sorted({r["algorithm"] for r in errors} - set(algs))
    lines = [
        "## Over MAVLink: the ground station against the emulator",
        "",
        f"{len(pairs)} runs flown by the ground station (`Runner`, event-driven lockstep, "
        "pymavlink links over loopback UDP, the built-in emulator with PX4's interface: what "
        f"`fcdapf-gcs --speedup max` does), {len(errors)} failed; each beside its offline "
        "12-state twin (the `fleet_model` run of the same scenario and algorithm: the same "
        "vehicle model and flight controller). The numbers of a MAVLink run come from its "
        "telemetry log through the offline metrics. The ground station plans at 20 Hz, the "
        "offline sweep every 0.1 s: *12-state @ 20 Hz* is the offline model flown at the ground "
        "station's rate in the same task, which tells the planning rate's part from the "
        "stack's.",
        "",
        "| algorithm | pairs | both formed | MAVLink only | 12-state only | neither | agree "
        "| 12-state @ 20 Hz agrees with MAVLink | MAVLink errors |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    rows: dict[str, list[tuple[int, int]]] = {a: [] for a in algs}
    for _, a, m, o in pairs:
        rows[a].append((m, o))
    every = [p for a in algs for p in rows[a]]
    for label, sel in [*((f"`{a}`", rows[a]) for a in algs), ("all", every)]:
        fm = np.array([bool(runs["formed"][m]) for m, _ in sel], dtype=bool)
        fo = np.array([bool(runs["formed"][o]) for _, o in sel], dtype=bool)
        rt = np.array([bool(runs["rate_twin_formed"][m]) for m, _ in sel], dtype=bool)
        n = len(sel)
        n_err = sum(1 for r in errors if label in ("all", f"`{r['algorithm']}`"))
        lines.append(
            f"| {label} | {n} | {int(np.sum(fm & fo))} | {int(np.sum(fm & ~fo))} | "
            f"{int(np.sum(~fm & fo))} | {int(np.sum(~fm & ~fo))} | "
            f"{_pct(float(np.mean(fm == fo))) if n else '-'} | "
            f"{_pct(float(np.mean(rt == fm))) if n else '-'} | {n_err} |"
        )
    lines += [
        "",
        "First formed, where both formed: |MAVLink - twin| / twin.",
        "",
        "| algorithm | pairs | median | p90 | median signed | vs 12-state @ 20 Hz: pairs | median "
        "| p90 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, sel in [*((f"`{a}`", rows[a]) for a in algs), ("all", every)]:
        tm = np.array([runs["first_formed_s"][m] for m, _ in sel], dtype=np.float64)
        to = np.array([runs["first_formed_s"][o] for _, o in sel], dtype=np.float64)
        tr = np.array([runs["rate_twin_first_formed_s"][m] for m, _ in sel], dtype=np.float64)
        d, dr = _abs_pct(tm, to), _abs_pct(tm, tr)
        ok = np.isfinite(tm) & np.isfinite(to) & (to > 0)
        signed = 100.0 * (tm[ok] - to[ok]) / to[ok]

        def q(x: np.ndarray, p: float) -> str:
            return f"{np.quantile(x, p):.1f} %" if x.size else "-"

        lines.append(
            f"| {label} | {d.size} | {q(d, 0.5)} | {q(d, 0.9)} | "
            f"{f'{np.median(signed):+.1f} %' if signed.size else '-'} | {dr.size} | "
            f"{q(dr, 0.5)} | {q(dr, 0.9)} |"
        )
    listed = []
    for sid, a, m, o in pairs:
        why = _disagreement(runs, m, o, sim)
        if why is not None:
            listed.append(f"* {sid} `{a}`: {why}.")
    listed += [
        f"* {r['scenario_id']} `{r['algorithm']}`: MAVLink run failed: "
        f"{str(r['error']).splitlines()[-1][:200]}"
        for r in sorted(errors, key=lambda r: r["run_id"])
    ]
    lines += ["", f"Pairs that disagree on formed or on a collision, or failed: {len(listed)}.", ""]
    lines += listed[:MAX_LISTED]
    if len(listed) > MAX_LISTED:
        lines.append(f"* ... and {len(listed) - MAX_LISTED} more.")
    lines += [
        "",
        "Print a scenario with `fcdapf-sweep scenario SPEC INDEX`; a MAVLink run's log is "
        "`DIR/mavlink/SCENARIO/ALGORITHM/mav.tlog` (`fcdapf-gcs export` that folder for its "
        "CSV, summary and plot).",
        "",
    ]
    return lines


def _figures(runs: Runs, fig_dir: Path) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    for model in ("point_mass", "fleet_model"):
        algs = runs.algorithms(model)
        if not algs:
            continue
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for a in algs:
            m = runs.select(model, a)
            ratio = np.where(runs["formed"][m], runs["ratio"][m], np.inf)
            x, f = ecdf(ratio)
            ax.step(np.concatenate([[1.0], x]), np.concatenate([[0.0], f]), where="post", label=a)
        ax.set_xlim(1.0, 5.0)
        ax.set_ylim(0.0, 1.0)
        ax.set_xlabel("settled time / lower bound")
        ax.set_ylabel("share of runs formed within")
        ax.set_title(f"ECDF of the ratio to the bound ({model.replace('_', ' ')})")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
        paths[f"ecdf_{model}"] = fig_dir / f"sweep_ecdf_{model}.png"
        fig.savefig(
            paths[f"ecdf_{model}"], dpi=110, bbox_inches="tight", metadata={"Software": None}
        )
        plt.close(fig)
    algs = runs.algorithms("point_mass")
    for column, edges, label in (
        ("density", DENSITY_BINS, "static obstacle density (covered fraction)"),
        ("n_vehicles", SIZE_BINS, "formation size (vehicles)"),
    ):
        integer = column == "n_vehicles"
        labels = _bin_labels(edges, integer)
        idx = np.digitize(runs[column], edges[1:-1], right=integer)
        fig, axes = plt.subplots(1, len(algs), figsize=(3.2 * len(algs), 3.6), sharey=True)
        axes = np.atleast_1d(axes)
        for ax, a in zip(axes, algs, strict=True):
            m = runs.select("point_mass", a)
            bottom = np.zeros(len(labels))
            for mode in MODES:
                share = np.array(
                    [
                        np.mean(runs["failure_mode"][m & (idx == k)] == mode)
                        if np.any(m & (idx == k))
                        else 0.0
                        for k in range(len(labels))
                    ]
                )
                ax.bar(labels, share, bottom=bottom, label=mode)
                bottom += share
            ax.set_title(a)
            ax.tick_params(axis="x", rotation=45)
            ax.set_xlabel(label, fontsize=8)
        axes[0].set_ylabel("share of runs failed")
        axes[-1].legend(fontsize=8)
        paths[column] = fig_dir / f"sweep_failures_{column}.png"
        fig.savefig(paths[column], dpi=110, bbox_inches="tight", metadata={"Software": None})
        plt.close(fig)
    return paths


def _geo_quality(runs: Runs) -> list[str]:
    """``fcdapf_geo`` on point masses against the planner-quality target (issue 11: success >= 99
    %, median ratio <= 1.10, no run with a collision), and what is left."""
    m = runs.select("point_mass", "fcdapf_geo")
    if not m.any():
        return []
    modes = runs["failure_mode"][m]
    ratio = runs["ratio"][m]
    formed = runs["formed"][m]
    n = int(m.sum())
    success = float(np.mean(runs["success"][m]))
    median = _quantile(np.where(formed, ratio, np.inf), 0.5)
    collided = int(np.sum(modes == "collision"))
    parts = [f"{md} {int(np.sum(modes == md))}" for md in MODES]
    worst = np.argsort(-np.where(formed, ratio, np.inf))[:5]
    ids = [f"{runs['scenario_id'][m][k]}" for k in worst]
    moving = runs["n_moving"][m] > 0
    med_static = float(np.median(ratio[formed & ~moving])) if np.any(formed & ~moving) else math.nan
    med_moving = float(np.median(ratio[formed & moving])) if np.any(formed & moving) else math.nan

    def verdict(ok: bool) -> str:
        return "met" if ok else "not met"

    return [
        "| what | `fcdapf_geo`, point masses | target | |",
        "|---|---|---|---|",
        f"| success | {100 * success:.2f} % | >= 99 % | {verdict(success >= 0.99)} |",
        f"| median ratio to the bound | {_fmt(median)} | <= 1.10 | {verdict(median <= 1.10)} |",
        f"| runs with a collision | {collided} | 0 | {verdict(collided == 0)} |",
        "",
        f"{n} runs; failures {', '.join(parts)}; median ratio without moving obstacles "
        f"{_fmt(med_static)}, with {_fmt(med_moving)}. Worst scenarios (print one with "
        f"`fcdapf-sweep scenario SPEC INDEX`): {', '.join(ids)}.",
    ]


def write_report(out_dir: str | Path, doc: str | Path, fig_dir: str | Path | None = None) -> Path:
    """Write the report page ``doc`` and its figures (default ``<doc dir>/figures``)."""
    out_dir, doc = Path(out_dir), Path(doc)
    fig_dir = Path(fig_dir) if fig_dir is not None else doc.parent / "figures"
    manifest = read_manifest(out_dir)
    runs = Runs(out_dir)
    figs = _figures(runs, fig_dir)
    prov = manifest["provenance"]
    spec = manifest["spec"]

    def rel(p: Path) -> str:
        return os.path.relpath(p, doc.parent)

    n_sc = len(set(runs["scenario_id"]))
    gen = spec["generator"]
    per_side = gen["formation"]["followers_per_side"]
    lines = [
        f"# Sweep `{spec['name']}`: FCD vs FCDAPF on {n_sc} generated scenarios",
        "",
        f"Generated by `fcdapf-sweep report {out_dir.name}` from the Parquet results of "
        f"`fcdapf-sweep run`; do not edit by hand. {runs.n} runs finished "
        f"({runs.n_errors} errors not counted below). Scenarios: seed {spec['seed']}, maps "
        f"{gen['map_side_m'][0]}-{gen['map_side_m'][1]} m, static obstacle density "
        f"{gen['static']['density'][0]}-{gen['static']['density'][1]}, "
        f"{gen['moving']['count'][0]}-{gen['moving']['count'][1]} moving obstacles, V formations "
        f"of {per_side[0]}-{per_side[1]} followers per side or "
        f"explicit goals (`fcdapf_mav/sweep/spec.py` documents every key).",
        "",
        "**Success** = formed (every vehicle within the tolerance of its slot and settled, held "
        "to the end: the formation detector's `settled_s`) with no collision. **Ratio** = settled "
        "time / the scenario's lower bound (shortest paths around the inflated obstacles at "
        "cruise speed); median and p90 count runs that never formed as ∞. **Trapped** = not "
        "formed with a vehicle that stopped making progress; **timeout** = not formed otherwise.",
        "",
    ]
    for model, title in (("point_mass", "Point masses"), ("fleet_model", "12-state model")):
        if not runs.algorithms(model):
            continue
        lines += [f"## {title}", "", *headline(runs, model), ""]
        key = f"ecdf_{model}"
        lines += [f"![ECDF {model}]({rel(figs[key])})", ""]
    lines += mavlink_section(runs, spec["sim"])
    lines += [
        "## Failures against obstacle density and formation size (point masses)",
        "",
        "Share of failed runs per bin (dominant mode in brackets).",
        "",
        *failure_table(runs, "point_mass", "density", DENSITY_BINS),
        "",
        f"![failures vs density]({rel(figs['density'])})",
        "",
        *failure_table(runs, "point_mass", "n_vehicles", SIZE_BINS),
        "",
        f"![failures vs size]({rel(figs['n_vehicles'])})",
        "",
        "## The paper's claims",
        "",
        *claims(runs),
        "",
        "## The planner-quality target",
        "",
        *_geo_quality(runs),
        "",
        "## How this page is made",
        "",
        "```",
        "fcdapf-sweep run SPEC.yaml --out DIR            # local Dask cluster, every core",
        "fcdapf-sweep run SPEC.yaml --out DIR --workers 1",
        "fcdapf-sweep run SPEC.yaml --out DIR --scheduler tcp://HOST:PORT   # any Dask cluster",
        "fcdapf-sweep run SPEC.yaml --out DIR --mavlink-logs none   # keep no MAVLink .tlog",
        "fcdapf-sweep report DIR --doc docs/sweep.md     # this page and docs/figures/sweep_*.png",
        "fcdapf-sweep scenario SPEC.yaml INDEX           # one generated scenario as mission YAML",
        "```",
        "",
        "The spec format is the docstring of `fcdapf_mav/sweep/spec.py`; scenario `i` is drawn "
        "from `(seed, i)` alone and only valid scenarios are kept (starts and slots free and "
        "reachable on the planning grid, `fcdapf_mav/sweep/generator.py`). Each run is one Dask "
        "task; results go to `DIR/runs/part-*.parquet` as they finish, so Ctrl-C (exit 130) "
        "keeps them and the same command resumes without redoing a finished run; a worker that "
        "dies costs only the run it was computing. A MAVLink run (spec key `mavlink`) is such a "
        "task too: the worker flies the ground station against the built-in emulator on its own "
        "loopback ports and keeps the run's `.tlog` in `DIR/mavlink/` (`--mavlink-logs`). Every "
        "Parquet part carries the provenance "
        "below in its metadata (`fcdapf.provenance`). Remote workers need this package "
        "installed (`pip install fcdapf-mav`).",
        "",
        "## Provenance",
        "",
        f"fcdapf-mav {prov['version']}, git {prov['git_revision']}, Python {prov['python']}, "
        f"NumPy {prov['numpy']}; sweep started {prov['created_utc']}; spec `{prov['spec_source']}`"
        f" (also in `{out_dir.name}/sweep.json` and in every Parquet part's metadata).",
        "",
    ]
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text("\n".join(lines), encoding="utf-8")
    return doc

"""The ground-station benchmark's page: Markdown and headline rows from the measured runs.

``benchmarks/bench_gcs.py`` measures and hands its raw numbers (the dicts it also writes with
``--json``) to :func:`markdown`, :func:`lockstep_markdown` and :func:`paced_markdown`; each
returns its section and the rows it adds to the block of ``docs/performance.md``;
:func:`many_markdown` the many-vehicle section.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pages import page_head


def fmt(x: Any, nd: int = 1) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def formed(r: dict[str, Any]) -> str:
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
        "Every run is the real thing: `Runner` -> one pymavlink link per vehicle (its hub) ->",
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
            f"{formed(r)} |"
        )
    lines += [
        "",
        "## Speed-up ladder (`v_formation`, fcdapf, wall clock)",
        "",
        "| speedup asked | formed | first formed (s) | wall (s) | vehicle (s) "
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
        "## First formed: lockstep over MAVLink against the offline 12-state simulator",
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


def _many_head(r: dict[str, Any]) -> str:
    iv = r.get("interval_vehicle_ms", {})
    return (
        f"setpoint p50 / p99 {fmt(iv.get('p50'))} / {fmt(iv.get('p99'))} ms (worst vehicle "
        f"{fmt(r.get('worst_vehicle_p99_ms'))}), plan rate {fmt(r.get('plan_hz'))} Hz, "
        f"vehicle/wall {fmt(r['speed_ratio'], 2)}, GCS CPU share {fmt(r['gcs_cpu_share'], 2)}, "
        f"links lost {r['links_lost']}"
    )


def lockstep_markdown(
    wall: dict[str, Any], baseline: dict[str, Any] | None = None
) -> tuple[str, list[tuple[str, str, str]]]:
    """Section 4 and its headline row (``baseline``: the same driven runs at another revision,
    from ``--baseline``)."""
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
        "planning. *driven*: `gcs.lockstep`, every hand-off an event, the last thread to wait",
        "drives (while planning, the runner's thread alone plans, advances and reads).",
        "",
        "| lockstep | run | vehicle (s) | flight wall (s) | flight speed-up | run wall (s) "
        "| run speed-up | first formed (s) | min separation (m) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    runs = [("paced", wall["paced"]), ("driven", wall["driven"])]
    if baseline is not None:
        runs.append((f"driven at {baseline['rev']}", baseline["lockstep_driven"]))
    for kind, rows in runs:
        for k, r in enumerate(rows):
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
        + " (first formed time, minimum separation and the driver's advances equal; the test"
        " `tests/gcs/test_lockstep.py` compares every message of two runs).",
    ]
    heads: list[tuple[str, str, str]] = []
    if driven and wall["paced"]:
        best = min(driven, key=lambda r: r["flight_wall_s"])
        med = _median_run(driven)
        base = wall["paced"][0]
        was = ""
        if baseline is not None and baseline["lockstep_driven"]:
            b = _median_run(baseline["lockstep_driven"])
            was = (
                f"; median at {baseline['rev']} in the same run {fmt(b['flight_wall_s'], 2)} s "
                f"({fmt(b['vehicle_s'] / b['flight_wall_s'], 1)}x)"
            )
        heads.append(
            (
                "`v_formation` at `--speedup max` (lockstep, deterministic)",
                f"flight **{fmt(best['flight_wall_s'], 2)} s** wall for "
                f"{fmt(best['vehicle_s'])} s ({fmt(best['vehicle_s'] / best['flight_wall_s'], 1)}"
                f"x; median of {len(driven)} {fmt(med['flight_wall_s'], 2)} s, "
                f"{fmt(med['vehicle_s'] / med['flight_wall_s'], 1)}x), whole run "
                f"{fmt(best['run_wall_s'], 2)} s{was}; paced baseline "
                f"{fmt(base['flight_wall_s'], 1)} s ("
                f"{fmt(base['vehicle_s'] / base['flight_wall_s'], 2)}x)",
                ">= 30x",
            )
        )
    return "\n".join(lines) + "\n", heads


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
        "connection to the last vehicle command (`summary.json` `run`). *Same flight*: first",
        "formed time, minimum separation and the driver's advances equal to the `max` run's. The",
        "wall-clock ladder above (`--wall-clock`, the emulator on its own clock) is the baseline.",
        "",
        "| --speedup | formed | first formed (s) | min separation (m) | flight wall (s) "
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
                "never a failsafe",
            )
        )
    return "\n".join(lines) + "\n", heads


def _median_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run of median flight wall time (the lower middle one of an even count)."""
    ordered = sorted(runs, key=lambda r: r["flight_wall_s"])
    return ordered[(len(ordered) - 1) // 2]


def many_markdown(
    many: dict[str, Any], baseline: dict[str, Any] | None = None
) -> tuple[str, list[tuple[str, str, str]]]:
    """Section 6: many vehicles in real time, the emulator in the ground station's process (the
    baseline) or in its own; ``baseline``: the same runs at another revision (``--baseline``),
    one row each below."""
    lines = [
        "",
        "## Many vehicles in real time (`--wall-clock`, speedup 1)",
        "",
        "`fcdapf-gcs --mission M --wall-clock [--emulator-process]`: the emulator on its own",
        "clock, as real vehicles; the ground station must keep up. *In its own process*: the",
        "emulator as a child process (`--emulator-process`), so the ground station's links",
        "(served by one thread, `gcs/links/hub.py`) and planner no longer share one interpreter",
        "lock with the physics and the telemetry encoding. Setpoint intervals in vehicle time,",
        "all vehicles pooled from 0.5 s after the planning start, and the worst vehicle's own",
        "p99 (target <= 75 ms, nominal 50 ms). Processor share: processor seconds / wall",
        "seconds of the process (1.0 = one core). *Links lost*: vehicles whose link the ground",
        "station reported lost at least once. *Plan rate*: planning ticks per vehicle second",
        "(the mission asks 20 Hz; a runner late for a tick skips it, the links re-send the",
        "latest setpoint meanwhile). `v_formation_100` asks only for the telemetry it reads",
        "(`rates.telemetry_hz`) and boots",
        "the emulated vehicles at those rates (`emulator.streams: mission`).",
        "",
        "| run | p50 (ms) | p99 (ms) | max (ms) | worst vehicle p99 (ms) | vehicle/wall "
        "| plan rate (Hz) | GCS CPU share | emulator CPU share | links lost | formed "
        "| load after |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = list(many.items())
    if baseline is not None:
        rows += [(f"{label}, at {baseline['rev']}", r) for label, r in baseline["many"].items()]
    for label, r in rows:
        iv = r.get("interval_vehicle_ms", {})
        lines.append(
            f"| {label} | {fmt(iv.get('p50'))} | {fmt(iv.get('p99'))} | {fmt(iv.get('max'))} "
            f"| {fmt(r.get('worst_vehicle_p99_ms'))} | {fmt(r['speed_ratio'], 2)} "
            f"| {fmt(r.get('plan_hz'))} | {fmt(r['gcs_cpu_share'], 2)} "
            f"| {fmt(r['emulator_cpu_share'], 2)} "
            f"| {r['links_lost']} / {r['vehicles']} | {formed(r)} | {fmt(r['load_after'])} |"
        )
    heads = []
    base_many = {} if baseline is None else baseline["many"]
    for label, r in many.items():
        if r["vehicles"] >= 100:
            text = _many_head(r)
            if label in base_many:
                text += f" (at {baseline['rev']}: {_many_head(base_many[label])})"
            heads.append(
                (
                    f"{r['vehicles']} vehicles in real time, emulator in its own process",
                    text,
                    "p99 <= 75 ms (each vehicle), ratio >= 0.99, none lost",
                )
            )
    return "\n".join(lines) + "\n", heads

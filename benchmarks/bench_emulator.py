"""Emulator benchmark (run by hand): real-time capacity and speedup.

    python benchmarks/bench_emulator.py [--quick] [--write] [--baseline REV] [--rounds N]

``--quick`` runs 4 s per case instead of 10 s (full run about 3 minutes on an idle machine);
``--write`` writes ``docs/performance-emulator.md`` and its block of ``docs/performance.md``;
``--baseline REV`` measures the package at git revision REV too, in the same run, side by side;
``--rounds N`` measures the speed rows (3 and 1 vehicles: wall ratios and processor time) N times
more, each in a process of its own and alternating with the baseline's, and reports their
medians: this shared machine's speed drifts by a third over minutes, and rounds that alternate
see the same drift. ``--only-speed`` measures the speed rows alone (what a round runs).

1. Real-time capacity: the largest N (from a ladder) that one emulator process holds at speedup 1
   with 500 Hz physics and every telemetry stream at 10 Hz (heartbeat 1 Hz), then with PX4's
   default onboard rates. "Holds" = vehicle time / wall time >= 0.99 and no lag reset over the run.
2. Speedup: vehicle-time / wall-time ratio for 3 vehicles asked to run at --speedup 1000 (as fast
   as the scheduler goes), PX4 default rates, all three flying (armed, hovering at 2.5 m).

Telemetry is sent to loopback ports nobody listens on, so the kernel drops it after the emulator
has paid for encoding and ``sendto``; a real client would add its own cost in its own process.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from pages import (
    add_baseline_arguments,
    argv,
    command_line,
    machine_facts,
    machine_line,
    measure_at_revision,
    measure_here,
    page_head,
    revision_name,
    write_page,
)

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.emulator import Emulator, EmulatorConfig
from fcdapf_mav.emulator.harness import free_udp_ports
from fcdapf_mav.emulator.telemetry import STREAMS


def _config(n: int, speedup: float, rates: dict[str, float]) -> EmulatorConfig:
    return EmulatorConfig(
        n_vehicles=n,
        speedup=speedup,
        remote_ports=tuple(free_udp_ports(1) * n),
        local_port_base=0,
        rates_hz=rates,
        boot_time_s=0.0,
        max_lag_s=0.5,
    )


def _fly_all(emu: Emulator) -> None:
    def go(e: Emulator) -> None:
        for v in e.vehicles:
            v.arm(force=True)
            v.set_behaviour(Behaviour.TAKEOFF, alt_m=2.5)

    emu.call(go)


def run(n: int, speedup: float, rates: dict[str, float], seconds: float) -> dict[str, float]:
    """Run ``n`` vehicles for ``seconds`` of wall time; return ratio, lag resets, CPU share."""
    emu = Emulator(_config(n, speedup, rates))
    emu.start()
    try:
        _fly_all(emu)
        time.sleep(0.5)  # benchmark warm-up in wall time (not a test waiting on state)
        s0 = emu.stats()
        c0 = time.process_time()
        time.sleep(seconds)
        s1 = emu.stats()
        c1 = time.process_time()
    finally:
        emu.stop()
    wall = s1.wall_time_s - s0.wall_time_s
    frames = sum(link["tx_frames"] for link in s1.links) - sum(
        link["tx_frames"] for link in s0.links
    )
    return {
        "ratio": (s1.vehicle_time_s - s0.vehicle_time_s) / wall,
        "lag_resets": s1.lag_resets - s0.lag_resets,
        "cpu": (c1 - c0) / wall,
        "frames_per_s": frames / wall,
    }


def ten_hz() -> dict[str, float]:
    """Every stream at 10 Hz, heartbeat 1 Hz."""
    return {d.name: (1.0 if d.name == "HEARTBEAT" else 10.0) for d in STREAMS}


LADDER = [25, 50, 100, 150, 200, 250]
"""Fleet sizes tried for real-time capacity, up to the most one emulator process holds
(``EmulatorConfig.n_vehicles`` <= 250: MAVLink system ids are 1-255)."""


def capacity(rates: dict[str, float], ladder: list[int], seconds: float) -> tuple[int, list]:
    """Largest ``n`` of ``ladder`` held in real time, and every row tried (the first that falls
    behind ends the ladder)."""
    best, rows = 0, []
    for n in ladder:
        r = run(n, 1.0, rates, seconds)
        ok = r["ratio"] >= 0.99 and r["lag_resets"] == 0
        rows.append((n, r, ok))
        print(
            f"  N={n:4d}  ratio {r['ratio']:.3f}  lag resets {r['lag_resets']:.0f}  "
            f"CPU {100 * r['cpu']:.0f}%  {r['frames_per_s']:.0f} frames/s  "
            f"{'holds' if ok else 'FALLS BEHIND'}",
            flush=True,
        )
        if not ok:
            break
        best = n
    return best, rows


def _held(rows: list, best: int) -> str:
    """``**150** (59 % CPU, 39 k frames/s); 200 falls behind (ratio 0.989)`` from ladder rows."""
    if not best:
        return "none of the ladder"
    r = next(r for n, r, ok in rows if n == best)
    txt = (
        f"**{best}** ({100 * r['cpu']:.0f} % of one core, {r['frames_per_s'] / 1e3:.0f} k frames/s)"
    )
    behind = [(n, r) for n, r, ok in rows if not ok]
    if behind:
        n, r = behind[0]
        txt += f"; {n} falls behind (ratio {r['ratio']:.3f}, {r['lag_resets']:.0f} lag resets)"
    else:
        txt += "; the top of the ladder"
    return txt


def _two_processes(n_each: int, rates: dict[str, float], seconds: float) -> list[dict[str, float]]:
    """Two emulator processes of ``n_each`` vehicles at once, real time (one per core): how a
    fleet beyond MAVLink's system-id range (1-255, ``EmulatorConfig.n_vehicles`` <= 250) is
    emulated on this machine. Each entry is one process's :func:`run` result."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        jobs = [pool.apply_async(run, (n_each, 1.0, rates, seconds)) for _ in range(2)]
        return [j.get(timeout=seconds * 10 + 120) for j in jobs]


def cpu_per_vehicle_s(n: int, rates: dict[str, float], seconds: float, repeats: int) -> float:
    """Processor seconds per vehicle second of ``n`` flying vehicles on the manual clock: the
    best of ``repeats`` ``advance(seconds)``. Other processes on a shared machine stretch the
    wall clock, not this (the noise-proof twin of the ratios)."""
    emu = Emulator(_config(n, 1.0, rates).with_changes(clock="manual"))
    emu.start()
    try:
        _fly_all(emu)
        emu.advance(0.5)
        best = math.inf
        for _ in range(repeats):
            c0 = time.process_time()
            emu.advance(seconds)
            best = min(best, time.process_time() - c0)
    finally:
        emu.stop()
    return best / seconds


TICK_PARTS = ("mode logic", "physics", "status", "kinematic", "sendto")
"""What :func:`tick_breakdown` times, in the scheduler's order."""


def tick_breakdown(n: int, ticks: int) -> dict[str, float]:
    """Wall microseconds per tick of ``n`` flying vehicles at PX4's rates (manual clock, best
    of 3 runs of ``ticks`` ticks), by part: each vehicle's mode logic (``pre_step``), the
    compiled physics and controller (``Fleet.step``), the status streams (``post_step``), the
    compiled kinematic telemetry (``KinematicWire.tick``) and ``sendto`` (every link flushed
    after each pass of ``MAX_TICKS_PER_PASS``). The parts are timed one by one as the scheduler
    calls them, in its order; a pass's socket poll is left out."""
    from fcdapf_mav.emulator.emulator import MAX_TICKS_PER_PASS

    emu = Emulator(_config(n, 1.0, {}).with_changes(clock="manual"))
    emu.start()
    try:
        _fly_all(emu)
        emu.advance(1.0)
        clock = time.perf_counter
        best: dict[str, float] = {}
        with emu.lock:  # the scheduler's own calls, in its order, each timed
            steps = emu.config.steps_per_tick
            for _ in range(3):
                spent = dict.fromkeys(TICK_PARTS, 0.0)
                for k in range(ticks):
                    t0 = clock()
                    for v in emu.vehicles:
                        v.pre_step(emu.time_s)
                    t1 = clock()
                    emu.fleet.step(steps)
                    emu._ticks += 1
                    t2 = clock()
                    for v in emu.vehicles:
                        v.post_step(emu.time_s)
                    t3 = clock()
                    emu.wire.tick(emu.time_s)
                    t4 = clock()
                    if k % MAX_TICKS_PER_PASS == MAX_TICKS_PER_PASS - 1:
                        for link, _ in emu._links:
                            link.flush()
                    t5 = clock()
                    for part, dt in zip(
                        TICK_PARTS, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True
                    ):
                        spent[part] += dt
                if not best or sum(spent.values()) < sum(best.values()):
                    best = spent
    finally:
        emu.stop()
    return {part: 1e6 * dt / ticks for part, dt in best.items()}


CPU_CASES = (
    ("cpu3_px4", 3, False, 5.0, 5),
    ("cpu3_10", 3, True, 5.0, 5),
    ("cpu250_px4", LADDER[-1], False, 2.0, 3),
    ("cpu250_10", LADDER[-1], True, 2.0, 3),
)
"""(key, vehicles, 10 Hz per stream instead of PX4's rates, seconds per advance, advances)."""


SPEED_KEYS = ("r3", "r3_10", "r1", "cpu3_px4", "cpu3_10")
"""The figures of the speed rows (what a round of ``--rounds`` measures)."""


def measure_speed(seconds: float) -> dict:
    """The speed rows' figures: 3 and 1 vehicles at ``--speedup 1000``, processor time of 3."""
    print("speedup, 3 vehicles, PX4 default rates, --speedup 1000:")
    r3 = run(3, 1000.0, {}, seconds)
    r3_10 = run(3, 1000.0, ten_hz(), seconds)
    r1 = run(1, 1000.0, {}, seconds)
    for label, r in (("3 vehicles", r3), ("3 vehicles, 10 Hz", r3_10), ("1 vehicle", r1)):
        print(f"  {label}: ratio {r['ratio']:.1f}x  CPU {100 * r['cpu']:.0f}%", flush=True)
    print("processor time per vehicle second, manual clock:")
    out: dict = {"r3": r3, "r3_10": r3_10, "r1": r1, "parts3": tick_breakdown(3, 2000)}
    print("  per tick:", ", ".join(f"{k} {v:.1f} us" for k, v in out["parts3"].items()))
    for key, n, ten, secs, repeats in CPU_CASES:
        if key in SPEED_KEYS:
            out[key] = cpu_per_vehicle_s(n, ten_hz() if ten else {}, secs, repeats)
            print(f"  {key}: {out[key]:.4f} s per vehicle-s", flush=True)
    return out


def median_of_rounds(rounds: list[dict]) -> dict:
    """Per speed key, the round with the median figure (a ratio row keeps that round's CPU and
    frame rate with it), every round's figure under ``"rounds"``, and the median round's tick
    breakdown."""
    out: dict = {"rounds": {}}
    for key in SPEED_KEYS:
        values = [r[key] for r in rounds]
        figure = [v["ratio"] if isinstance(v, dict) else v for v in values]
        order = sorted(range(len(values)), key=figure.__getitem__)
        out[key] = values[order[len(order) // 2]]
        out["rounds"][key] = figure
    if all("parts3" in r for r in rounds):  # the round whose tick took the median time
        parts = sorted((r["parts3"] for r in rounds), key=lambda d: sum(d.values()))
        out["parts3"] = parts[len(parts) // 2]
    return out


def measure(seconds: float) -> dict:
    """Every figure of the page, as plain numbers (what ``--json-out`` writes)."""
    print("real-time capacity, 10 Hz per stream:")
    n10, rows10 = capacity(ten_hz(), LADDER, seconds)
    print("real-time capacity, PX4 default rates:")
    npx4, rows_px4 = capacity({}, LADDER, seconds)
    print(f"{2 * LADDER[-1]} vehicles, two processes of {LADDER[-1]}, 10 Hz per stream:")
    pair = _two_processes(LADDER[-1], ten_hz(), seconds)
    for r in pair:
        print(
            f"  ratio {r['ratio']:.3f}  lag resets {r['lag_resets']:.0f}  CPU {100 * r['cpu']:.0f}%"
        )
    out = measure_speed(seconds)
    for key, n, ten, secs, repeats in CPU_CASES:
        if key not in SPEED_KEYS:
            out[key] = cpu_per_vehicle_s(n, ten_hz() if ten else {}, secs, repeats)
            print(f"  {key}: {out[key]:.4f} s per vehicle-s", flush=True)
    return {
        **out,
        "ten_hz": {"best": n10, "rows": rows10},
        "px4": {"best": npx4, "rows": rows_px4},
        "pair": pair,
    }


def _pair_text(pair: list[dict[str, float]]) -> str:
    held = all(r["ratio"] >= 0.99 and r["lag_resets"] == 0 for r in pair)
    ratios = " / ".join(f"{r['ratio']:.3f}" for r in pair)
    cpus = " / ".join(f"{100 * r['cpu']:.0f} %" for r in pair)
    return f"{'**held**' if held else 'not held'} (ratios {ratios}; {cpus} of a core each)"


def _cpu_text(cpu_s: float) -> str:
    x = 1.0 / cpu_s
    return (
        f"{1e3 * cpu_s:.2f} ms (**{x:.0f}x** on one core)"
        if x >= 10
        else (f"{1e3 * cpu_s:.0f} ms ({x:.1f}x on one core)")
    )


def _ratio_text(r: dict[str, float]) -> str:
    return (
        f"**{r['ratio']:.0f}x** ({100 * r['cpu']:.0f} % of one core, "
        f"{r['frames_per_s'] / 1e3:.0f} k frames/s)"
    )


def _parts_text(parts: dict[str, float]) -> str:
    """``38.9 us: physics 11.5, ...`` from :func:`tick_breakdown`."""
    total = sum(parts.values())
    return f"{total:.1f} us: " + ", ".join(f"{k} {v:.1f}" for k, v in parts.items())


def _times_real_time(key: str, figure: float) -> float:
    """One round's figure of ``key`` as a multiple of real time (processor time: 1 / it)."""
    return 1.0 / figure if key.startswith("cpu") else figure


def _spread(figures: dict, key: str) -> str:
    """``, median of 5 rounds: 180x-267x`` after a figure measured in rounds, else nothing."""
    values = figures.get("rounds", {}).get(key)
    if not values:
        return ""
    xs = sorted(_times_real_time(key, v) for v in values)
    return f", median of {len(xs)} rounds: {xs[0]:.0f}x-{xs[-1]:.0f}x"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 s per case instead of 10 s")
    ap.add_argument("--write", action="store_true", help="write docs/performance-emulator.md")
    ap.add_argument(
        "--rounds",
        type=int,
        default=0,
        metavar="N",
        help="measure the speed rows N more times, alternating with the baseline; medians",
    )
    ap.add_argument("--only-speed", action="store_true", help="measure the speed rows alone")
    add_baseline_arguments(ap)
    args = ap.parse_args()
    if args.rounds < 0 or (args.rounds and args.only_speed):
        ap.error("--rounds: expected N >= 1, and not with --only-speed")
    seconds = 4.0 if args.quick else 10.0
    facts = machine_facts()
    print(machine_line(facts))
    now = measure_speed(seconds) if args.only_speed else measure(seconds)
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(now))
    if args.json_out or args.only_speed:
        return
    quick = ["--quick"] if args.quick else []
    base = None
    if args.baseline:
        print(f"baseline: the package at {args.baseline}")
        base = measure_at_revision(args.baseline, "bench_emulator.py", quick)
    if args.rounds:
        speed_args = [*quick, "--only-speed"]
        mine, theirs = [], []
        for k in range(args.rounds):
            print(f"round {k + 1} of {args.rounds}: this tree", flush=True)
            mine.append(measure_here("bench_emulator.py", speed_args))
            if base is not None:
                print(f"round {k + 1} of {args.rounds}: {args.baseline}", flush=True)
                theirs.append(measure_at_revision(args.baseline, "bench_emulator.py", speed_args))
        now.update(median_of_rounds(mine))
        if base is not None:
            base.update(median_of_rounds(theirs))

    def both(key: str, fmt) -> str:
        text = fmt(now[key]) + _spread(now, key)
        if base is None:
            return text
        return f"{text} (was {fmt(base[key])}{_spread(base, key)})"

    def held(d: dict) -> str:
        return _held(d["rows"], d["best"])

    table = [
        (
            "vehicles held in real time in one process, 10 Hz per stream "
            "(13 streams + 1 Hz heartbeat)",
            both("ten_hz", held),
            ">= 100",
        ),
        (
            f"{2 * LADDER[-1]} vehicles held in real time, two processes of {LADDER[-1]}, "
            "10 Hz per stream",
            both("pair", _pair_text),
            ">= 500 vehicles",
        ),
        (
            "vehicles held in real time in one process, PX4 default onboard rates",
            both("px4", held),
            "-",
        ),
        (
            "vehicle/wall ratio, 3 vehicles, PX4 default rates, `--speedup 1000`",
            both("r3", _ratio_text),
            ">= 200x",
        ),
        (
            "vehicle/wall ratio, 3 vehicles, 10 Hz per stream",
            both("r3_10", lambda r: f"{r['ratio']:.0f}x"),
            "-",
        ),
        (
            "vehicle/wall ratio, 1 vehicle, PX4 default rates",
            both("r1", lambda r: f"{r['ratio']:.0f}x"),
            "-",
        ),
    ]
    for key, n, ten, _, _ in CPU_CASES:
        if key not in now or (base is not None and key not in base):
            continue  # a baseline run by an older version of this script
        table.append(
            (
                f"processor time per vehicle second, manual clock, {n} vehicles, "
                + ("10 Hz per stream" if ten else "PX4 default rates"),
                both(key, _cpu_text),
                ">= 200x (1 vehicle s in <= 5 ms)" if key == "cpu3_px4" else "-",
            )
        )
    lines = ["| measurement | result | target |", "| --- | --- | --- |"]
    lines += [f"| {w} | {m} | {t} |" for w, m, t in table]
    print("\n".join(lines))
    if not args.write:
        return
    cmd = command_line("bench_emulator.py", argv())
    was = (
        []
        if base is None
        else [
            f"*(was ...)*: the same measurement of the package at {revision_name(args.baseline)},",
            "run in the same benchmark run on the same machine (`--baseline`).",
            "",
        ]
    )
    if args.rounds:
        was += [
            f"The speed rows (3 and 1 vehicles) are the median of {args.rounds} rounds, each in a",
            "process of its own"
            + (", alternating with the baseline's" if base is not None else "")
            + ", with the lowest and the highest round beside it: this",
            "shared machine's speed drifts by a third over minutes.",
            "",
        ]
    text = [
        *page_head("Emulator performance", "bench_emulator.py", cmd, facts),
        "One emulator process, one scheduler thread, 500 Hz physics, every vehicle flying (armed,",
        "hovering at 2.5 m). Telemetry goes to loopback ports with no listener (the emulator pays",
        'for encoding and `sendto`; a client\'s cost is in its own process). "Held in real time"',
        f"= vehicle/wall ratio >= 0.99 over {seconds:g} s with no lag reset; the ladder of fleet",
        f"sizes is {', '.join(str(n) for n in LADDER)} and stops at the first that falls behind.",
        f"{LADDER[-1]} is the most one process emulates: MAVLink system ids are 1-255, one per",
        "vehicle of a network. A larger fleet is several processes (several networks); the",
        f"{2 * LADDER[-1]}-vehicle row runs two at once, one per core.",
        "",
        *was,
        *lines,
        "",
        "The processor-time rows run the same fleets on the manual clock (`advance()`), best",
        "of several runs: another process on a shared machine moves them less than the",
        "wall-clock ratios above, but this virtual machine's own speed moves both (the rounds",
        "show by how much).",
        "",
        "Where the time goes at full speed: a 10 ms tick of 3 vehicles at PX4's rates took "
        + _parts_text(now["parts3"])
        + (
            ""
            if base is None or "parts3" not in base
            else f" (at {revision_name(args.baseline)}, same run: {_parts_text(base['parts3'])})"
        )
        + " (`tick_breakdown`: the scheduler's calls timed one by one on the manual clock).",
        "The physics and the kinematic telemetry are compiled (one call per tick for every",
        "vehicle, and every link: `emulator/wire_kernel.py` makes 271 of the about 290 frames",
        "per vehicle-second at PX4's rates); the mode logic and the status streams (HEARTBEAT,",
        "SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE, HOME_POSITION, the setpoint echo: about",
        "20 frames per vehicle-second, each filling only the parts of the vehicle's snapshot it",
        "reads) run in Python, per vehicle. Datagrams carry several frames, as PX4's do: one",
        "`sendto` per link per scheduler pass of up to 8 ticks.",
    ]
    write_page("emulator", "\n".join(text), table, cmd, facts)


if __name__ == "__main__":
    main()

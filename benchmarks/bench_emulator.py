"""Emulator benchmark (run by hand): real-time capacity and speedup.

    python benchmarks/bench_emulator.py [--quick] [--write]

``--quick`` runs 4 s per case instead of 10 s (full run about 3 minutes on an idle machine);
``--write`` writes ``docs/performance-emulator.md`` and its block of ``docs/performance.md``;
``--baseline REV`` measures the package at git revision REV too, in the same run, side by side.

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


CPU_CASES = (
    ("cpu3_px4", 3, False, 5.0, 5),
    ("cpu3_10", 3, True, 5.0, 5),
    ("cpu250_px4", LADDER[-1], False, 2.0, 3),
    ("cpu250_10", LADDER[-1], True, 2.0, 3),
)
"""(key, vehicles, 10 Hz per stream instead of PX4's rates, seconds per advance, advances)."""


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
    print("speedup, 3 vehicles, PX4 default rates, --speedup 1000:")
    r3 = run(3, 1000.0, {}, seconds)
    r3_10 = run(3, 1000.0, ten_hz(), seconds)
    r1 = run(1, 1000.0, {}, seconds)
    for label, r in (("3 vehicles", r3), ("3 vehicles, 10 Hz", r3_10), ("1 vehicle", r1)):
        print(f"  {label}: ratio {r['ratio']:.1f}x  CPU {100 * r['cpu']:.0f}%", flush=True)
    print("processor time per vehicle second, manual clock:")
    cpu = {}
    for key, n, ten, secs, repeats in CPU_CASES:
        cpu[key] = cpu_per_vehicle_s(n, ten_hz() if ten else {}, secs, repeats)
        print(f"  {key}: {cpu[key]:.4f} s per vehicle-s", flush=True)
    return {
        **cpu,
        "ten_hz": {"best": n10, "rows": rows10},
        "px4": {"best": npx4, "rows": rows_px4},
        "pair": pair,
        "r3": r3,
        "r3_10": r3_10,
        "r1": r1,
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 s per case instead of 10 s")
    ap.add_argument("--write", action="store_true", help="write docs/performance-emulator.md")
    add_baseline_arguments(ap)
    args = ap.parse_args()
    seconds = 4.0 if args.quick else 10.0
    facts = machine_facts()
    print(machine_line(facts))
    now = measure(seconds)
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(now))
        return
    base = None
    if args.baseline:
        print(f"baseline: the package at {args.baseline}")
        base = measure_at_revision(
            args.baseline, "bench_emulator.py", ["--quick"] if args.quick else []
        )

    def both(key: str, fmt) -> str:
        return fmt(now[key]) if base is None else f"{fmt(now[key])} (was {fmt(base[key])})"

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
        "of several runs: what another process on a shared machine does not move, unlike the",
        "wall-clock ratios above it.",
        "",
        "Where the time goes at full speed, per 10 ms tick of 3 vehicles (measured in-process,",
        "no profiler): the compiled controller + RK4 step (about 10 us), the mode logic and",
        "failsafes of each vehicle (about 4 us), the compiled telemetry call that schedules,",
        "encodes and frames every link's kinematic streams (`emulator/wire_kernel.py`: 271 of the",
        "about 290 frames per vehicle-second at PX4's rates; 2 us with nothing due, 7-8 us with",
        "frames), the status streams still encoded in Python (HEARTBEAT, SYS_STATUS, battery,",
        "home, setpoint echo: about 20 frames per vehicle-second, about 5 us each with their",
        "status snapshot) and `sendto`. Datagrams carry several frames, as PX4 does: one",
        "`sendto` per link per scheduler pass of up to 8 ticks.",
    ]
    write_page("emulator", "\n".join(text), table, cmd, facts)


if __name__ == "__main__":
    main()

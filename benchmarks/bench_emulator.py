"""Emulator benchmark (run by hand): real-time capacity and speedup.

    /work/venv/bin/python benchmarks/bench_emulator.py            # full run, ~3 minutes
    /work/venv/bin/python benchmarks/bench_emulator.py --quick    # shorter runs

1. Real-time capacity: the largest N (from a ladder) that one emulator process holds at speedup 1
   with 500 Hz physics and every telemetry stream at 10 Hz (heartbeat 1 Hz), then with PX4's
   default onboard rates. "Holds" = vehicle time / wall time >= 0.99 and no lag reset over the run.
2. Speedup: vehicle-time / wall-time ratio for 3 vehicles asked to run at --speedup 1000 (as fast
   as the scheduler goes), PX4 default rates, all three flying (armed, hovering at 2.5 m).

Telemetry is sent to loopback ports nobody listens on, so the kernel drops it after the emulator
has paid for encoding and ``sendto``; a real client would add its own cost in its own process.
Prints a Markdown table (copied into docs/performance-emulator.md).
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import time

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


def capacity(rates: dict[str, float], ladder: list[int], seconds: float) -> tuple[int, list]:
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    seconds = 4.0 if args.quick else 10.0
    model = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next(
        (ln.split(":", 1)[1].strip() for ln in model.splitlines() if "Model name" in ln), "?"
    )
    nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    print(f"machine: {model}, nproc {nproc}, Python {platform.python_version()}")
    print("real-time capacity, 10 Hz per stream:")
    n10, _ = capacity(ten_hz(), [25, 50, 100, 150, 200, 250], seconds)
    print("real-time capacity, PX4 default rates:")
    npx4, _ = capacity({}, [25, 50, 100, 150, 200, 250], seconds)
    print("speedup, 3 vehicles, PX4 default rates, --speedup 1000:")
    r3 = run(3, 1000.0, {}, seconds)
    print(
        f"  ratio {r3['ratio']:.1f}x  CPU {100 * r3['cpu']:.0f}%  {r3['frames_per_s']:.0f} frames/s"
    )
    r1 = run(1, 1000.0, {}, seconds)
    print(f"  (1 vehicle: ratio {r1['ratio']:.1f}x)")
    print()
    print("| measurement | result |")
    print("| --- | --- |")
    print(f"| vehicles held in real time, 500 Hz physics, 10 Hz per stream | {n10} |")
    print(f"| vehicles held in real time, PX4 default rates | {npx4} |")
    print(f"| vehicle/wall time ratio, 3 vehicles, PX4 default rates | {r3['ratio']:.0f}x |")
    print(f"| vehicle/wall time ratio, 1 vehicle, PX4 default rates | {r1['ratio']:.0f}x |")


if __name__ == "__main__":
    main()

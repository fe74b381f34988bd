"""Relay benchmark (run by hand): datagrams per second through ``fcdapf-relay`` on loopback.

    python benchmarks/bench_relay.py             # 5 runs per case, ~1 minute
    python benchmarks/bench_relay.py --runs 3 --datagrams 10000
    python benchmarks/bench_relay.py --write     # also docs/performance-relay.md + overview block

1. Capacity: a sender thread pushes PX4-like datagrams (5 frames packed, 190 bytes: HEARTBEAT,
   ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, GLOBAL_POSITION_INT) or single frames
   through one link, in bursts it paces on the relay's receive counter so no socket buffer
   overflows; a receiver thread reads them. Reported: the relay loop thread's own CPU time per
   datagram (``pthread_getcpuclockid``; the best measure on a shared machine) and the wall
   throughput of the whole closed loop (sender, relay and receiver share the GIL), median over
   runs, for: no faults; 10 % loss + 20 ± 5 ms delay each way; per-message rules (drop only
   HEARTBEAT, 1 % corruption) with the event log written to a file.
2. Real load: the emulator (1 PX4-flavour vehicle, speedup 10) sending through the relay to a
   pymavlink-free UDP reader for a few seconds: datagrams/s through the relay and the share of
   one core its loop used.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from pages import argv, command_line, machine_facts, machine_line, page_head, write_page
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.relay import Faults, LinkConfig, Relay, RelayConfig

BURST = 500


def px4_datagram() -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [
        mavlink2.MAVLink_heartbeat_message(2, 12, 129, 393216, 4, 3),
        mavlink2.MAVLink_attitude_message(12345, 0.01, -0.02, 1.5, 0.001, 0.002, 0.003),
        mavlink2.MAVLink_attitude_quaternion_message(
            12345, 0.9, 0.1, 0.1, 0.1, 0, 0, 0, [0, 0, 0, 0]
        ),
        mavlink2.MAVLink_local_position_ned_message(12345, 1.0, 2.0, -3.0, 0.1, 0.2, 0.0),
        mavlink2.MAVLink_global_position_int_message(
            12345, 473977420, 85455940, 491000, 3000, 10, 20, 0, 9000
        ),
    ]
    return b"".join(m.pack(mav) for m in frames)


def single_datagram() -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return mavlink2.MAVLink_attitude_message(12345, 0.01, -0.02, 1.5, 0, 0, 0).pack(mav)


def thread_cpu_s(thread: threading.Thread) -> float:
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))  # type: ignore[arg-type]


def capacity_run(
    datagram: bytes, n: int, faults: tuple[Faults, ...], events: Path | None
) -> dict[str, float]:
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.5)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    link = LinkConfig(
        listen=("127.0.0.1", 0), gcs=gcs.getsockname(), name="b", to_gcs=faults, to_vehicle=faults
    )
    relay = Relay(RelayConfig(links=(link,), seed=1, events_path=events))
    received = 0

    def receive() -> None:
        nonlocal received
        while True:
            try:
                gcs.recv(65535)
            except (TimeoutError, OSError):
                return
            received += 1

    relay.start()
    try:
        loop = relay._thread  # the benchmark reads the loop thread's CPU clock
        assert loop is not None
        to = relay.listen_address(0)
        rx = threading.Thread(target=receive)
        rx.start()
        cpu0, t0 = thread_cpu_s(loop), time.perf_counter()
        sent = 0
        while sent < n:
            for _ in range(min(BURST, n - sent)):
                sender.sendto(datagram, to)
            sent += min(BURST, n - sent)
            relay.wait_for(
                lambda r, s=sent: r.counters()["b"].to_gcs.rx_datagrams >= s, 10.0, poll_s=2e-4
            )
        relay.wait_for(lambda r: r.pending() == 0, 10.0, poll_s=2e-4)
        wall = time.perf_counter() - t0
        cpu = thread_cpu_s(loop) - cpu0
        rx.join()
        c = relay.counters()["b"].to_gcs
    finally:
        relay.stop()
        gcs.close()
        sender.close()
    return {
        "cpu_us": 1e6 * cpu / n,
        "wall_per_s": n / wall,
        "lost_in_kernel": n - c.rx_datagrams,
        "received": received,
    }


def emulator_run(seconds: float) -> dict[str, float]:
    from fcdapf_mav.emulator import emulated_vehicles
    from fcdapf_mav.emulator.harness import free_udp_ports

    with emulated_vehicles(n=1, speedup=10) as sim:
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gcs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        port = free_udp_ports(1)[0]
        gcs.bind(("127.0.0.1", port))
        gcs.settimeout(0.2)
        listen = int(sim.connection_strings[0].rsplit(":", 1)[1])
        relay = Relay(RelayConfig(links=(LinkConfig(listen=listen, gcs=port, name="e"),)))
        stop = threading.Event()

        def receive() -> None:
            while not stop.is_set():
                try:
                    gcs.recv(65535)
                except (TimeoutError, OSError):
                    pass

        relay.start()
        rx = threading.Thread(target=receive)
        rx.start()
        try:
            loop = relay._thread
            assert loop is not None
            relay.wait_for(lambda r: r.counters()["e"].to_gcs.rx_datagrams > 100, 10.0)
            c0, cpu0, t0 = relay.counters()["e"].to_gcs, thread_cpu_s(loop), time.perf_counter()
            v0 = sim.emulator.time_s
            time.sleep(seconds)  # benchmark window in wall time (not a test waiting on state)
            c1, cpu1, t1 = relay.counters()["e"].to_gcs, thread_cpu_s(loop), time.perf_counter()
            v1 = sim.emulator.time_s
        finally:
            stop.set()
            rx.join()
            relay.stop()
            gcs.close()
    wall = t1 - t0
    return {
        "datagrams_per_s": (c1.rx_datagrams - c0.rx_datagrams) / wall,
        "frames_per_s": (c1.rx_frames - c0.rx_frames) / wall,
        "cpu_share": (cpu1 - cpu0) / wall,
        "send_errors": c1.send_errors,
        "speed": (v1 - v0) / wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--datagrams", type=int, default=20000)
    ap.add_argument("--write", action="store_true", help="write docs/performance-relay.md")
    args = ap.parse_args()
    facts = machine_facts()
    print(machine_line(facts))
    tmp = Path(tempfile.mkdtemp(prefix="bench-relay-"))
    cases = [
        ("no faults", ()),
        ("10 % loss + 20 ± 5 ms each way", (Faults(drop=0.1, delay_ms=20, jitter_ms=5),)),
        (
            "drop HEARTBEAT only + 1 % corrupt, event log",
            (Faults(drop=1.0, messages=("HEARTBEAT",)), Faults(corrupt=0.01)),
        ),
    ]
    rows = []
    for shape, datagram in (
        ("PX4 packed, 5 frames", px4_datagram()),
        ("1 frame", single_datagram()),
    ):
        for name, faults in cases:
            events = tmp / "events.jsonl" if "event log" in name else None
            runs = [
                capacity_run(datagram, args.datagrams, faults, events) for _ in range(args.runs)
            ]
            cpu = statistics.median(r["cpu_us"] for r in runs)
            wall = statistics.median(r["wall_per_s"] for r in runs)
            lost = max(r["lost_in_kernel"] for r in runs)
            rows.append((shape, len(datagram), name, cpu, 1e6 / cpu, wall, lost))
            print(f"  {shape} / {name}: {cpu:.1f} us/datagram, {wall:.0f} datagrams/s", flush=True)
    emu = [emulator_run(3.0) for _ in range(3)]
    lines = [
        "| datagram | bytes | faults | relay CPU per datagram | capacity (one core) | "
        "closed-loop throughput | lost in kernel |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for shape, size, name, cpu, cap, wall, lost in rows:
        lines.append(
            f"| {shape} | {size} | {name} | {cpu:.1f} µs | {cap:,.0f}/s | {wall:,.0f}/s | {lost} |"
        )
    d = statistics.median(r["datagrams_per_s"] for r in emu)
    f = statistics.median(r["frames_per_s"] for r in emu)
    share = statistics.median(r["cpu_share"] for r in emu)
    speed = statistics.median(r["speed"] for r in emu)
    emu_line = (
        f"The built-in emulator (1 PX4-flavour vehicle, speedup 10, default rates) through the "
        f"relay, median of {len(emu)} x 3 s: {d:,.0f} datagrams/s ({f:,.0f} frames/s), the "
        f"relay loop at {100 * share:.0f} % of one core, the emulator at {speed:.1f}x real time."
    )
    print("\n".join(lines) + "\n\n" + emu_line)
    if not args.write:
        return
    cmd = command_line("bench_relay.py", argv())
    text = [
        *page_head("Relay performance", "bench_relay.py", cmd, facts),
        f"{args.runs} runs of {args.datagrams:,} datagrams per case, median. The sender, the",
        "relay and the receiver share one process, so the closed-loop throughput is below the",
        "relay's own capacity: one core divided by its CPU per datagram, measured on the relay",
        "loop thread's own CPU clock.",
        "",
        *lines,
        "",
        emu_line,
    ]
    no_fault = [r for r in rows if r[2] == "no faults"]
    heads = [
        (
            f"relay CPU per datagram, {shape} ({size} B), no faults",
            f"**{cpu:.1f} µs** ({cap:,.0f}/s on one core)",
            "-",
        )
        for shape, size, _, cpu, cap, _, _ in no_fault
    ]
    heads.append(
        (
            "emulator through the relay (1 vehicle, speedup 10)",
            f"{d:,.0f} datagrams/s, relay at {100 * share:.0f} % of a core",
            "-",
        )
    )
    write_page("relay", "\n".join(text), heads, cmd, facts)


if __name__ == "__main__":
    main()

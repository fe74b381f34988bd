"""Real autopilots next to the emulator (run by hand): the same missions, the same ground station.

    FCDAPF_SITL_DIR=../shared/sitl python benchmarks/bench_real_sitl.py [--write] [--json FILE]

For each shipped SITL mission (PX4 SIH with the pymavlink and the MAVSDK backend, ArduPilot
Copter raw SITL, ArduPilot experiments 2 and 3 with the moving obstacle as ADS-B from
``fcdapf-gcs traffic``), boots real SITL at the mission's starts (the tests' harness,
``tests/sitl/real_sitl.py``, under the machine lock), flies it with ``Runner`` and records formation
time (first formed, ``fcdapf_mav.formation_detector``), held fraction, exit and wall time; then
flies the same scenario on the built-in emulator's matching flavour at the same speed-up.
``--write`` writes ``docs/performance-real_sitl.md`` and its block of ``docs/performance.md``.
About 6 minutes here (2 cores).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml
from pages import argv, command_line, machine_facts, machine_line, publish

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "sitl"))

from real_sitl import booted, mission_homes, sitl_dir  # noqa: E402  (the tests' harness)

from fcdapf_mav.gcs.mission import parse_mission  # noqa: E402
from fcdapf_mav.gcs.runner import Runner  # noqa: E402
from fcdapf_mav.gcs.traffic_source import source_for  # noqa: E402

MISSIONS = ROOT / "missions"
CASES = (
    # label, autopilot, mission, scenario override (a mission whose scenario to take), backend,
    # speed-up asked of the simulator (PX4 2x: three instances at 5x starve the machine, see
    # tests/sitl/test_real_flights.py PX4_SPEED_FACTOR)
    ("PX4 SIH, pymavlink", "px4", "v_formation_px4_sitl.yaml", None, "pymavlink", 2.0),
    ("PX4 SIH, MAVSDK", "px4", "v_formation_px4_sitl.yaml", None, "mavsdk", 2.0),
    ("ArduPilot, exp. 1", "ardupilot", "v_formation_ardupilot_sitl.yaml", None, "pymavlink", 10.0),
    (
        "ArduPilot, exp. 2",
        "ardupilot",
        "v_formation_ardupilot_sitl.yaml",
        "v_formation_exp2.yaml",
        "pymavlink",
        10.0,
    ),
    (
        "ArduPilot, exp. 3 (ADS-B obstacle)",
        "ardupilot",
        "v_formation_exp3_ardupilot_sitl.yaml",
        None,
        "pymavlink",
        10.0,
    ),
)


def mission_doc(name: str, scenario_from: str | None, backend: str, log_dir: Path) -> dict:
    doc = yaml.safe_load((MISSIONS / name).read_text())
    if scenario_from is not None:
        doc["scenario"] = yaml.safe_load((MISSIONS / scenario_from).read_text())["scenario"]
    for v in doc["vehicles"]:
        v["link"] = backend
    doc["log"] = {"dir": str(log_dir)}
    return doc


def fly(doc: dict, speedup: float, emulator: bool) -> dict[str, Any]:
    doc = dict(doc)
    if emulator:
        autopilot = doc.get("autopilot", "px4")
        # the emulator numbers the vehicles in the scenario's order
        doc["vehicles"] = [{"name": v["name"]} for v in doc["vehicles"]]
        doc["emulator"] = {"autopilot": autopilot}
        doc["autopilot"] = "auto"
        doc.pop("traffic", None)  # the emulator publishes the moving obstacles itself
    mission = parse_mission(doc, str(MISSIONS / "bench.yaml"), MISSIONS)
    source = None
    if mission.traffic is not None:
        source = source_for(mission, speedup).start()
    t0 = time.monotonic()
    try:
        res = Runner(mission, speedup=speedup).run()
    finally:
        if source is not None:
            source.stop()
    return {
        "ok": res.ok,
        "first_formed_s": res.first_formed_s,
        "held_fraction": res.held_fraction,
        "min_separation_m": res.min_separation_m,
        "wall_s": round(time.monotonic() - t0, 1),
        "reason": res.reason,
    }


def cell(r: dict[str, Any]) -> str:
    if r["first_formed_s"] is None:
        return f"no ({r['reason'][:50]})"
    held = "-" if r["held_fraction"] is None else f"{r['held_fraction']:.2f}"
    return f"{r['first_formed_s']:.1f} s, held {held}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true")
    p.add_argument("--json")
    args = p.parse_args()
    logging.basicConfig(level=logging.ERROR)
    directory, reason = sitl_dir()
    if directory is None:
        print(f"bench_real_sitl: {reason}", file=sys.stderr)
        return 2
    from fcdapf_mav.planner.fuzzy import default_surface

    default_surface()  # compiled before any simulator takes the cores
    facts = machine_facts()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for k, (label, autopilot, name, scen, backend, speedup) in enumerate(CASES):
            doc = mission_doc(name, scen, backend, tmp / f"runs-{k}")
            homes = mission_homes(MISSIONS / name)
            with booted(directory, autopilot, homes, speedup, tmp / f"state-{k}", 60.0):  # type: ignore[arg-type]
                real = fly(doc, speedup, emulator=False)
            emu = fly(doc, speedup, emulator=True)
            rows.append({"case": label, "speedup": speedup, "real": real, "emulator": emu})
            print(json.dumps(rows[-1]), flush=True)
    cmd = command_line("bench_real_sitl.py", argv())
    lines = [
        "# Performance: real autopilots next to the emulator",
        "",
        f"Generated by `FCDAPF_SITL_DIR=../shared/sitl {cmd}`.",
        "",
        machine_line(facts),
        "",
        "Each shipped SITL mission flown by the ground station on real SITL booted at the",
        "mission's starts (`../shared/sitl`, raw ArduPilot without MAVProxy), then the same",
        "scenario on the built-in emulator's flavour at the same speed-up. Formation time is the",
        "first formed time (every vehicle within tolerance and settled, held for the dwell),",
        "held fraction the share of the time after it during which it held.",
        "",
        "| case | speed-up asked | real SITL | emulator | real wall (s) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['speedup']:g} | {cell(r['real'])} | {cell(r['emulator'])} | "
            f"{r['real']['wall_s']:.0f} |"
        )
    text = "\n".join(lines) + "\n"
    formed = sum(r["real"]["first_formed_s"] is not None for r in rows)
    heads = [("real SITL missions formed", f"{formed} / {len(rows)}", "all")]
    publish("real_sitl", text, heads, cmd, facts, write=args.write, json_path=args.json, raw=rows)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("FCDAPF_SITL_DIR", str(ROOT.parent / "shared" / "sitl"))
    sys.exit(main())

"""No planner kernel compiles in flight: ``kernels.compile_for_flight`` (called by the runner before
any vehicle arms) prepares every argument type a flight calls the kernels with.

A kernel compiling on its first call in flight holds up the setpoints for as long as numba takes
(seconds on a fresh install, with the interpreter lock held in bursts): PX4 leaves OFFBOARD after
1 s without one. In a process that has already run other tests the kernels are compiled already
and would hide the fault, so the flights run in a fresh interpreter that compares each
dispatcher's compiled signatures after ``compile_for_flight`` with those after the flights.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from .conftest import load, mission_doc

ROOT = Path(__file__).resolve().parents[2]
WATCHED = ("fcdapf_mav.planner", "fcdapf_mav.formation_detector", "fcdapf_mav.gcs")
"""Modules whose kernels run in the ground station (the emulator's are not flight software)."""
POLYGON = {"type": "polygon", "vertices_cells": [[30, 70], [40, 70], [40, 75], [30, 75]]}


def _signatures() -> dict[str, set[str]]:
    """Every numba dispatcher of the watched modules -> its compiled signatures."""
    from numba.core.registry import CPUDispatcher

    out: dict[str, set[str]] = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith(WATCHED):
            continue
        for attr, obj in list(vars(mod).items()):
            if isinstance(obj, CPUDispatcher):
                out[f"{name}.{attr}"] = {str(sig) for sig in obj.overloads}
    return out


def _fly_fresh(missions_json: str) -> None:
    """In the fresh interpreter: compile for flight, fly each mission in lockstep, print what
    compiled after the preparation (JSON on the last line)."""
    from fcdapf_mav.gcs.mission import load_mission
    from fcdapf_mav.gcs.runner import Runner
    from fcdapf_mav.planner import kernels

    kernels.compile_for_flight()
    before = _signatures()
    report: dict[str, Any] = {"flights": [], "compiled_in_flight": {}}
    for path in json.loads(missions_json):
        res = Runner(load_mission(path), lockstep=True).run()
        report["flights"].append(
            {"mission": path, "ok": res.ok, "reason": res.reason, "ticks": res.plan_ticks}
        )
    for name, sigs in _signatures().items():
        new = sigs - before.get(name, set())
        if new:
            report["compiled_in_flight"][name] = sorted(new)
    print(json.dumps(report))


def test_no_planner_kernel_compiles_in_flight(tmp_path):
    """Static circles with FCDAPF's escape (v_formation), then a moving obstacle beside a polygon
    (exp3 with one added): every kernel type they use is prepared before the flight."""
    import yaml

    docs = {
        "v_formation": mission_doc("v_formation.yaml"),
        "exp3_polygon": mission_doc("v_formation_exp3.yaml"),
    }
    docs["exp3_polygon"]["scenario"]["obstacles"]["static"].append(POLYGON)
    paths = []
    for name, doc in docs.items():
        doc["log"] = {"dir": str(tmp_path / name)}
        load(doc, tmp_path / name)  # valid as written
        p = tmp_path / f"{name}.yaml"
        p.write_text(yaml.safe_dump(doc))
        paths.append(str(p))
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); "
        "from tests.gcs.test_flight_compiles import _fly_fresh; _fly_fresh(sys.argv[2])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(ROOT), json.dumps(paths)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    for flight in report["flights"]:
        assert flight["ok"], flight
        assert flight["ticks"] > 100, flight
    assert report["compiled_in_flight"] == {}, report["compiled_in_flight"]

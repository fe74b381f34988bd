"""``fcdapf-gcs --speedup``: no speed-up breaks the flight on the built-in emulator.

Vehicle time waits for the ground station (event-driven lockstep, paced at ``K``), so a speed-up
the machine cannot hold is absorbed, not lost as an offboard failsafe, and flies the flight of
``--speedup max``; ``--wall-clock`` (the emulator on its own clock) refuses what two cores do not
hold. How fast each runs is a benchmark's (benchmarks/bench_gcs.py), not asserted here.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from fcdapf_mav.gcs.cli import EXIT_INVALID, EXIT_OK, WALL_CLOCK_MAX_SPEEDUP
from fcdapf_mav.gcs.cli import main as gcs_main

from .conftest import MISSIONS, mission_doc
from .test_lockstep import _csv_without_wall_time


def _mission_file(tmp_path: Path) -> Path:
    doc = mission_doc("v_formation.yaml", "fcdapf", log={"dir": str(tmp_path / "runs")})
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--speedup", "0"], "expected a number > 0 or 'max', got '0'"),
        (["--speedup", "fast"], "expected a number > 0 or 'max', got 'fast'"),
        (["--speedup", "nan"], "expected a number > 0 or 'max', got 'nan'"),
        (["--speedup", "-3"], "expected a number > 0 or 'max', got '-3'"),
        (["--wall-clock", "--speedup", "40"], f"at most {WALL_CLOCK_MAX_SPEEDUP:g}"),
        (["--wall-clock", "--speedup", "max"], "--speedup max is more than"),
        (["--lockstep", "--wall-clock"], "exclude each other"),
    ],
)
def test_speedup_arguments_are_checked(args, expected, tmp_path, capsys) -> None:
    code = gcs_main(["--mission", str(_mission_file(tmp_path)), *args])
    assert code == EXIT_INVALID
    assert expected in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()  # nothing flown, nothing written


@pytest.mark.parametrize("flag", [["--speedup", "max"], ["--lockstep"], ["--wall-clock"]])
def test_clock_options_need_the_built_in_emulator(flag, capsys) -> None:
    code = gcs_main(["--mission", str(MISSIONS / "v_formation_px4_sitl.yaml"), *flag])
    assert code == EXIT_INVALID
    assert "need the built-in emulator" in capsys.readouterr().err


@pytest.mark.timeout(180)
def test_an_unreachable_speedup_is_absorbed_and_flies_the_lockstep_flight(
    flights, tmp_path, capsys
) -> None:
    """``--speedup 1000`` is far beyond two cores: vehicle time waits for the ground station,
    the run forms with nobody failing safe, and it is the flight of the unpaced lockstep."""
    run_dir = tmp_path / "run"
    argv = ["--mission", str(_mission_file(tmp_path)), "--speedup", "1000", "--run-dir"]
    assert gcs_main([*argv, str(run_dir), "-q"]) == EXIT_OK
    out = capsys.readouterr().out
    summary = json.loads((run_dir / "summary.json").read_text())
    run = summary["run"]
    assert run["clock"].startswith("lockstep") and run["speedup_asked"] == 1000
    assert 0 < run["speedup_achieved"] < 1000  # absorbed
    assert run["vehicle_s"] > summary["formation"]["first_formed_s"]
    printed = re.search(r"\(([0-9.]+)x, asked 1000x\)", out)
    assert printed, out  # the summary keeps 2 decimals, the line 1: compared within rounding
    assert float(printed.group(1)) == pytest.approx(run["speedup_achieved"], abs=0.06)
    unpaced = flights.get("v_formation.yaml", "fcdapf", lockstep=True)
    assert unpaced.runner.driver is not None and not unpaced.runner.pace
    for v in unpaced.mission.vehicles:
        name = f"vehicle_{v.name}.csv"
        assert _csv_without_wall_time(run_dir / name) == _csv_without_wall_time(
            unpaced.result.run_dir / name
        ), name

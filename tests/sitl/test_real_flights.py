"""The shipped SITL missions flown by ``fcdapf-gcs`` on real PX4 SITL (SIH) and real ArduPilot
Copter SITL (raw binary, no MAVProxy in between), sped up, each instance booted at the start of
its mission vehicle. Every flight: exit 0, formation, and a run folder whose .tlog, CSVs,
summary and plot agree with each other.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from fcdapf_mav.gcs.cli import EXIT_OK
from fcdapf_mav.gcs.cli import main as gcs_main
from fcdapf_mav.logs.tlog import read_tlog

from .real_sitl import booted, mission_homes

pytestmark = pytest.mark.sitl

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
PX4_SPEED_FACTOR = 2.0
"""Three PX4 SIH instances at 5x take 1.5 of this machine kind's 2 cores (44 % each, measured
with top); their MAVLink threads, which lockstep does not pace, then answer commands 1-8 vehicle
seconds late and skip seconds of telemetry, and the ground station's arm times out. At 2x they
take 20-30 % each and the flight is the same as at 1x (docs/real-vehicles.md)."""
ARDUPILOT_SPEEDUP = 10.0
REAL_FORMATION_S = 600.0
"""Vehicle seconds allowed to form (the missions say 300). On real autopilots a follower can
linger in a local minimum of the potential map before an obstacle for a minute or two before it
slips past (ArduPilot experiment 3: 120 s once, not within 300 s once; docs/real-vehicles.md):
a planner finding these flights report, not a link failure they exist to catch."""
MAP_ALGORITHM = "fcdapf_geo"
"""Experiments 2 and 3 fly the paper's maps with the geodesic variant. With the paper's ``fcdapf``
yellow meets the obstacle at (25, 20) head on (it lies 1 m from the straight line to its goal);
on real ArduPilot where it tips off that front is chaotic, and in one CI run it was still
dancing there after 550 s (other runs: 38-66 s, docs/real-vehicles.md). Experiment 1 flies the
paper's ``fcdapf`` on both autopilots; these two exist to fly the obstacle maps and the ADS-B
traffic through the real stack, which the geodesic variant does without local minima."""


@pytest.fixture(scope="module", autouse=True)
def compiled_fuzzy_surface() -> None:
    """Compile the fuzzy rule base's lookup surface (seconds of CPU, cached per process) before
    any simulator boots: the flights then measure flying, not this process's start-up."""
    from fcdapf_mav.planner.fuzzy import default_surface

    default_surface()


@pytest.fixture
def sitl(sitl_directory: Path, tmp_path: Path) -> Iterator[Any]:
    """``sitl(autopilot, mission_path, speedup)``: boots one set for this test (machine lock
    held), stops it after the test whatever happened."""
    from contextlib import ExitStack

    with ExitStack() as stack:

        def boot(autopilot: str, mission: Path, speedup: float) -> Any:
            return stack.enter_context(
                booted(
                    sitl_directory,
                    autopilot,  # type: ignore[arg-type]
                    mission_homes(mission),
                    speedup,
                    tmp_path / f"{autopilot}-state",
                    60.0,
                )
            )

        yield boot


def mission_copy(src: Path, tmp_path: Path, **changes: Any) -> Path:
    """``src`` with ``changes`` applied (``vehicles_link`` sets every vehicle's backend,
    ``algorithm`` the scenario's planner), its scenario made absolute, logs under tmp."""
    doc = yaml.safe_load(src.read_text())
    link = changes.pop("vehicles_link", None)
    algorithm = changes.pop("algorithm", None)
    if link is not None:
        for v in doc["vehicles"]:
            v["link"] = link
    doc.update(changes)
    if algorithm is not None:
        if isinstance(doc["scenario"], str):
            doc["scenario"] = yaml.safe_load((src.parent / doc["scenario"]).read_text())
        doc["scenario"]["algorithm"] = {"name": algorithm}
    elif isinstance(doc["scenario"], str):
        doc["scenario"] = str((src.parent / doc["scenario"]).resolve())
    doc["log"] = {"dir": str(tmp_path / "runs")}
    doc["timeouts"] = dict(doc.get("timeouts", {}), formation_s=REAL_FORMATION_S)
    out = tmp_path / src.name
    out.write_text(yaml.safe_dump(doc))
    return out


def fly(mission: Path, run_dir: Path, speedup: float) -> dict[str, Any]:
    """``fcdapf-gcs --mission M --speedup K --run-dir D``: exit 0; the run folder's summary."""
    rc = gcs_main(
        ["--mission", str(mission), "--speedup", f"{speedup:g}", "--run-dir", str(run_dir)]
    )
    assert rc == EXIT_OK, f"fcdapf-gcs exited {rc}; see {run_dir}"
    return json.loads((run_dir / "summary.json").read_text())


def check_run_folder(run_dir: Path, summary: dict[str, Any], names: list[str]) -> None:
    """.tlog, CSVs, summary and plot agree: every vehicle's CSV has the summary's final point,
    the .tlog holds the vehicles' heartbeats, the plot exists."""
    assert (run_dir / "trajectory.png").stat().st_size > 10_000
    recs = list(read_tlog(run_dir / "mav.tlog"))
    hb = {r.msg.get_srcSystem() for r in recs if r.msg.get_type() == "HEARTBEAT"}
    assert hb >= {1, 2, 3, 255}, hb
    f = summary["formation"]
    assert f["first_formed_s"] is not None and 0.0 < f["held_fraction"] <= 1.0
    for name in names:
        v = summary["vehicles"][name]
        with (run_dir / f"vehicle_{name}.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        assert len(rows) > 100, name
        last = [float(rows[-1][k]) for k in ("north_m", "east_m", "down_m")]
        assert last == pytest.approx(v["final_pos_ned_m"], abs=1e-3), (name, last, v)
        # formed within 1 m (first_formed_s above); then held for hold_s and landed or held:
        # a real autopilot drifts a little on the way down (PX4: 1.7 m seen)
        assert v["final_distance_to_goal_m"] < 3.0, (name, v)


@pytest.mark.parametrize(("link", "at_end"), [("pymavlink", "land"), ("mavsdk", "hold")])
def test_px4_sitl_flies_the_v_formation(sitl, tmp_path, link, at_end):
    """Both backends on 3 real PX4; the MAVSDK flight ends holding (its landing is the same
    NAV_LAND the pymavlink flight proves, and 25 s of vehicle time the suite can spare)."""
    src = MISSIONS / "v_formation_px4_sitl.yaml"
    flight = dict(yaml.safe_load(src.read_text())["flight"], at_end=at_end)
    mission = mission_copy(src, tmp_path, vehicles_link=link, flight=flight)
    sitl("px4", src, PX4_SPEED_FACTOR)
    run_dir = tmp_path / "run"
    summary = fly(mission, run_dir, PX4_SPEED_FACTOR)
    check_run_folder(run_dir, summary, ["green", "yellow", "blue"])


def test_ardupilot_sitl_raw_flies_the_v_formation(sitl, tmp_path):
    src = MISSIONS / "v_formation_ardupilot_sitl.yaml"
    mission = mission_copy(src, tmp_path)
    sitl("ardupilot", src, ARDUPILOT_SPEEDUP)
    run_dir = tmp_path / "run"
    summary = fly(mission, run_dir, ARDUPILOT_SPEEDUP)
    check_run_folder(run_dir, summary, ["green", "yellow", "blue"])


def test_ardupilot_sitl_flies_experiment_2(sitl, tmp_path):
    """The paper's experiment 2 (four static obstacles) on real ArduPilot (``MAP_ALGORITHM``)."""
    src = MISSIONS / "v_formation_ardupilot_sitl.yaml"
    exp2 = yaml.safe_load((MISSIONS / "v_formation_exp2.yaml").read_text())
    mission = mission_copy(src, tmp_path, scenario=exp2["scenario"], algorithm=MAP_ALGORITHM)
    sitl("ardupilot", mission, ARDUPILOT_SPEEDUP)
    run_dir = tmp_path / "run"
    summary = fly(mission, run_dir, ARDUPILOT_SPEEDUP)
    check_run_folder(run_dir, summary, [v["name"] for v in exp2["scenario"]["vehicles"]])


def test_ardupilot_sitl_flies_experiment_3_with_the_obstacle_as_adsb(sitl, tmp_path):
    """The paper's experiment 3: the moving obstacle reaches the ground station as ADSB_VEHICLE
    from the simulated receiver (``fcdapf-gcs traffic``), starting at the planning start
    (``MAP_ALGORITHM``)."""
    from fcdapf_mav.gcs.mission import load_mission
    from fcdapf_mav.gcs.traffic_source import source_for

    src = MISSIONS / "v_formation_exp3_ardupilot_sitl.yaml"
    mission = mission_copy(src, tmp_path, algorithm=MAP_ALGORITHM)
    sitl("ardupilot", src, ARDUPILOT_SPEEDUP)
    source = source_for(load_mission(mission), ARDUPILOT_SPEEDUP).start()
    run_dir = tmp_path / "run"
    try:
        summary = fly(mission, run_dir, ARDUPILOT_SPEEDUP)
    finally:
        source.stop()
    assert source.started.is_set() and source.sent > 10
    check_run_folder(run_dir, summary, ["green", "yellow", "blue"])
    adsb = [r for r in read_tlog(run_dir / "mav.tlog") if r.msg.get_type() == "ADSB_VEHICLE"]
    assert len(adsb) > 10 and {r.msg.get_srcSystem() for r in adsb} == {200}

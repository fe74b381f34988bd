"""The paper's three experiments flown end to end: ground station -> real loopback UDP -> built-in
emulator (12-state model + PX4-like autopilot), with fcd, fcdapf and the geodesic variant.

The runs are in lockstep (the runner advances the emulator's manual clock one planning period at
a time and waits for that instant's telemetry and for the setpoints to be applied): the offline
simulator's loop, over MAVLink, deterministic. Each must never bring two vehicles closer than the
planner's safety distance, land every vehicle, reach formation, and first form (``first_formed_s``,
the one formation detector) within 10 % of the offline simulator's ``first_formed_s`` flying the
same mission with the same 12-state model and controller (``planner.fleet_model``) at the same
planning rate. One wall-clock run (``SPEEDUP`` x real time, the emulator on its own clock) of
each experiment with fcdapf must reach formation safely too; its time is not compared (see
docs/performance-gcs.md: timing jitter changes which way a vehicle dodges in experiments 2 and 3).

Plain ``fcd`` in experiments 1 and 2 is a knife edge (``KNIFE_EDGE``): its unweighted map has a
local minimum on yellow's way, 40 m short of its slot in front of the obstacle at (25, 20), and
the way into it is a strip one or two cells wide along yellow's diagonal, so centimetres decide
whether a flight falls in (the lockstep flight does, the offline 12-state flight passes by). Those
flights are held to safety and a clean end only. The mechanism is checked deterministically
instead (``test_fcd_holds_in_its_local_minimum_like_the_offline_simulator``): yellow starts inside
the minimum's cell, and the ground station and the offline simulator both hold it at the cell's
centre, both report not formed, and leave every vehicle at the same place within
``SAME_PLACE_M``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import pytest

from fcdapf_mav.planner.fleet_model import FleetModel
from fcdapf_mav.planner.metrics import compute_metrics
from fcdapf_mav.planner.sim import simulate

from .conftest import FORMATION_TIMEOUT_S, LOCKSTEP_PACE, MISSIONS, fly, load, mission_doc

EXPERIMENTS = ("v_formation.yaml", "v_formation_exp2.yaml", "v_formation_exp3.yaml")
ALGORITHMS = ("fcd", "fcdapf", "fcdapf_geo")
FIRST_FORMED_TOLERANCE = 0.10
"""Relative difference allowed between the lockstep flight's and the offline first formed time."""
KNIFE_EDGE = {("v_formation.yaml", "fcd"), ("v_formation_exp2.yaml", "fcd")}
"""Flights whose formation is decided by centimetres (module docstring)."""
LOCAL_MINIMUM_START_CELLS = [17.9, 16.1]
"""Yellow's start (map cells: x east, y north) inside the cell of fcd's local minimum in
experiments 1 and 2, off the cell's centre (17.5, 16.5) so that the planner has to fly it there."""
LOCAL_MINIMUM_NE_M = (16.5, 17.5)
"""The centre of that cell (north, east; m): where fcd holds yellow."""
SAME_PLACE_M = 0.25
"""The ground station's and the offline flight's final horizontal positions agree within this
(m): a quarter of a map cell, so both chose the same cells (they are measured 1e-4 m apart), and
less than yellow's 0.57 m from its start to the cell's centre."""


@functools.cache
def offline_first_formed_s(name: str, algorithm: str) -> float:
    """The offline simulator's first formed time of the mission, full model (s; NaN if none)."""
    mission = load(mission_doc(name, algorithm), MISSIONS)
    sc = mission.scenario  # planner period = the ground station's 1 / plan_hz
    res = simulate(sc, algorithm, model=FleetModel(sc.n), t_max_s=FORMATION_TIMEOUT_S)
    return float(compute_metrics(res).first_formed_s)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_reaches_formation_safely(flights, name, algorithm):
    flight = flights.get(name, algorithm, lockstep=True)
    res = flight.result
    if (name, algorithm) in KNIFE_EDGE and not res.ok:
        # which side of the knife edge the flight fell is not asserted: only a clean stop
        assert res.reason.startswith(
            f"formation not reached within {FORMATION_TIMEOUT_S:g} s; in formation"
        ), res.reason
    else:
        assert res.ok, res.reason
        assert res.plan_ticks >= 20.0 * res.first_formed_s  # planning at >= 20 Hz
    # the runner's separation check runs on every planning tick ...
    safety_m = flight.mission.scenario.params.min_separation_m
    assert res.min_separation_m >= safety_m
    # ... and the log's, on the whole flight (20 Hz grid, from LOCAL_POSITION_NED)
    sep = res.export.summary["separation"]
    assert sep["ok"] and sep["min_m"] >= safety_m, sep
    for st in flight.statuses:
        assert not st.armed and st.landed and st.pos_ned_m[2] > -0.1, st


@pytest.mark.parametrize(
    ("name", "algorithm"),
    [(n, a) for n in EXPERIMENTS for a in ALGORITHMS if (n, a) not in KNIFE_EDGE],
)
def test_first_formed_matches_the_offline_simulator(flights, name, algorithm):
    flight = flights.get(name, algorithm, lockstep=True)
    assert flight.result.ok, flight.result.reason
    first = flight.result.first_formed_s
    ref = offline_first_formed_s(name, algorithm)
    assert first == pytest.approx(ref, rel=FIRST_FORMED_TOLERANCE), (
        f"{name}/{algorithm}: first formed {first} vs {ref} s offline"
    )
    # the log export measures the same time from the .tlog alone
    formation = flight.result.export.summary["formation"]
    assert formation["first_formed_s"] == pytest.approx(first, abs=0.15)


@pytest.mark.parametrize("name", sorted(n for n, _ in KNIFE_EDGE))
def test_fcd_holds_in_its_local_minimum_like_the_offline_simulator(tmp_path: Path, name: str):
    doc = mission_doc(name, "fcd")
    doc["scenario"]["vehicles"][1]["start_cells"] = LOCAL_MINIMUM_START_CELLS
    mission = load(doc, tmp_path)
    assert mission.vehicles[1].name == "yellow"
    flight = fly(mission, LOCKSTEP_PACE, lockstep=True)
    sc = mission.scenario
    offline = simulate(sc, "fcd", model=FleetModel(sc.n), t_max_s=FORMATION_TIMEOUT_S)
    metrics = compute_metrics(offline)
    # both report not formed: the offline run to its time limit, the ground station at the
    # same formation timeout with green and blue on their slots
    assert not metrics.formed and math.isnan(metrics.first_formed_s)
    assert offline.t_s[-1] == pytest.approx(FORMATION_TIMEOUT_S)
    res = flight.result
    assert not res.ok and res.first_formed_s is None
    assert res.reason.startswith(
        f"formation not reached within {FORMATION_TIMEOUT_S:g} s; in formation 2/3"
    ), res.reason
    summary = res.export.summary
    assert summary["formation"]["first_formed_s"] is None
    assert summary["formation"]["settled_s"] is None
    # both stop at the same place: yellow at the centre of the minimum's cell
    for k, v in enumerate(mission.vehicles):
        gcs_ne_m = summary["vehicles"][v.name]["final_pos_ned_m"][:2]
        assert gcs_ne_m == pytest.approx(offline.pos_ned_m[-1, k, :2], abs=SAME_PLACE_M), v.name
    assert offline.pos_ned_m[-1, 1, :2] == pytest.approx(LOCAL_MINIMUM_NE_M, abs=SAME_PLACE_M)
    # safely, and every vehicle landed
    assert res.min_separation_m >= sc.params.min_separation_m
    assert summary["separation"]["ok"]
    for st in flight.statuses:
        assert not st.armed and st.landed, st


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_wall_clock_run_reaches_formation_safely(flights, name):
    flight = flights.get(name, "fcdapf", lockstep=False)
    res = flight.result
    assert res.ok, res.reason
    assert res.min_separation_m >= flight.mission.scenario.params.min_separation_m
    assert res.export.summary["separation"]["ok"]
    for st in flight.statuses:
        assert not st.armed and st.landed, st

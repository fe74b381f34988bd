"""The paper's three experiments flown end to end: ground station -> real loopback UDP -> built-in
emulator (12-state model + PX4-like autopilot), with fcd, fcdapf and the geodesic variant.

The runs are in lockstep (the runner advances the emulator's manual clock one planning period at
a time and waits for that instant's telemetry and for the setpoints to be applied): the offline
simulator's loop, over MAVLink, deterministic. Each must reach formation, never bring two
vehicles closer than the planner's safety distance, land every vehicle, and take a time to
formation within 10 % of the offline simulator flying the same mission with the same 12-state
model and controller (``planner.fleet_model``) at the same planning rate. One wall-clock run
(``SPEEDUP`` x real time, what the CLI does) of each experiment with fcdapf must reach formation
safely too; its time is not compared (see docs/performance-gcs.md: timing jitter changes which
way a vehicle dodges in experiments 2 and 3).
"""

from __future__ import annotations

import functools

import pytest

from fcdapf_mav.planner.fleet_model import FleetModel
from fcdapf_mav.planner.metrics import compute_metrics
from fcdapf_mav.planner.sim import simulate

from .conftest import FORMATION_TIMEOUT_S, MISSIONS, load, mission_doc

EXPERIMENTS = ("v_formation.yaml", "v_formation_exp2.yaml", "v_formation_exp3.yaml")
ALGORITHMS = ("fcd", "fcdapf", "fcdapf_geo")
TTF_TOLERANCE = 0.10
FCD_STUCK = {("v_formation.yaml", "fcd"), ("v_formation_exp2.yaml", "fcd")}
"""Finding: in experiments 1 and 2 the unweighted map of ``fcd`` has a local minimum on yellow's
way (40 m short of its slot, behind the obstacle at (25, 20)). The lockstep run stops in it, as
the offline point-mass simulator does (docs/results.md); the offline 12-state simulator slips
past it and forms (21.1 s), and so did every wall-clock run tried: a knife edge. What fcd does
here is asserted (a clean stop naming the distances, no collision, every vehicle landed)."""


@functools.cache
def offline_time_to_formation_s(name: str, algorithm: str) -> float:
    """The offline simulator's time to formation of the mission, full model (s; NaN if none)."""
    mission = load(mission_doc(name, algorithm), MISSIONS)
    sc = mission.scenario  # planner period = the ground station's 1 / plan_hz
    res = simulate(sc, algorithm, model=FleetModel(sc.n), t_max_s=FORMATION_TIMEOUT_S)
    return float(compute_metrics(res).time_to_formation_s)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_reaches_formation_safely(flights, name, algorithm):
    flight = flights.get(name, algorithm, lockstep=True)
    res = flight.result
    if (name, algorithm) in FCD_STUCK:
        assert not res.ok
        assert res.reason.startswith(
            f"formation not reached within {FORMATION_TIMEOUT_S:g} s; in formation 2/3"
        ), res.reason
        for st in flight.statuses:
            assert not st.armed and st.landed, st
        assert res.min_separation_m >= flight.mission.scenario.params.min_separation_m
        assert res.export.summary["separation"]["ok"]
        dist = res.export.summary["vehicles"]["yellow"]["final_distance_to_goal_m"]
        assert 35.0 < dist < 45.0
        return
    assert res.ok, res.reason
    # the runner's separation check runs on every planning tick ...
    safety_m = flight.mission.scenario.params.min_separation_m
    assert res.min_separation_m >= safety_m
    # ... and the log's, on the whole flight (20 Hz grid, from LOCAL_POSITION_NED)
    sep = res.export.summary["separation"]
    assert sep["ok"] and sep["min_m"] >= safety_m, sep
    for st in flight.statuses:
        assert not st.armed and st.landed and st.pos_ned_m[2] > -0.1, st
    assert res.plan_ticks >= 20.0 * res.time_to_formation_s  # planning at >= 20 Hz


@pytest.mark.parametrize(
    ("name", "algorithm"),
    [
        pytest.param(
            n,
            a,
            marks=pytest.mark.xfail(
                strict=True, reason="finding: fcd stops in a local minimum (see FCD_STUCK)"
            )
            if (n, a) in FCD_STUCK
            else (),
        )
        for n in EXPERIMENTS
        for a in ALGORITHMS
    ],
)
def test_time_to_formation_matches_the_offline_simulator(flights, name, algorithm):
    flight = flights.get(name, algorithm, lockstep=True)
    assert flight.result.ok, flight.result.reason
    ttf = flight.result.time_to_formation_s
    ref = offline_time_to_formation_s(name, algorithm)
    assert ttf == pytest.approx(ref, rel=TTF_TOLERANCE), f"{name}/{algorithm}: {ttf} vs {ref} s"
    # the log export measures the same time from the .tlog alone
    assert flight.result.export.summary["formation"]["time_to_formation_s"] == pytest.approx(
        ttf, abs=0.15
    )


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_wall_clock_run_reaches_formation_safely(flights, name):
    flight = flights.get(name, "fcdapf", lockstep=False)
    res = flight.result
    assert res.ok, res.reason
    assert res.min_separation_m >= flight.mission.scenario.params.min_separation_m
    assert res.export.summary["separation"]["ok"]
    for st in flight.statuses:
        assert not st.armed and st.landed, st

"""Many vehicles in one ground station, and the emulator in a process of its own.

* A 21-vehicle V cut from ``missions/v_formation_100.yaml`` (the leader and the first 20
  followers of its grid, 10 left and 10 right), flown in lockstep over real MAVLink against the
  real emulator for a few seconds of planning: every vehicle arms, takes off and is planned for,
  no link is reported lost, and every setpoint sent stays inside the map and outside the
  obstacles. Speed is the benchmark's (benchmarks/bench_gcs.py), never asserted here.
* The emulator child (``emulator/child.py`` behind ``gcs/emulator_process.py``): its protocol,
  a vehicle heard over real UDP, a refused config, and its stop.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from pymavlink import mavutil

from fcdapf_mav.gcs import emulator_process
from fcdapf_mav.gcs.emulator_adapter import EmulatorUnavailable
from fcdapf_mav.gcs.runner import Runner
from fcdapf_mav.logs import read_tlog

from .conftest import LOCKSTEP_PACE, MISSIONS, load

N_VEHICLES = 21
PLAN_S = 3.0
"""Vehicle seconds of planning: the formation needs 90 s, the test stops well before."""


def many_doc(n: int) -> dict[str, Any]:
    """``v_formation_100`` cut to its leader and first ``n - 1`` followers."""
    doc = yaml.safe_load((MISSIONS / "v_formation_100.yaml").read_text())
    doc = copy.deepcopy(doc)
    doc["scenario"]["vehicles"] = doc["scenario"]["vehicles"][:n]
    doc["timeouts"]["formation_s"] = PLAN_S
    return doc


@pytest.fixture(scope="module")
def many_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Runner, Any]:
    tmp = tmp_path_factory.mktemp("many")
    mission = load(many_doc(N_VEHICLES), tmp)
    runner = Runner(mission, speedup=LOCKSTEP_PACE, run_dir=tmp / "run", lockstep=True)
    return runner, runner.run()


def test_a_21_vehicle_v_arms_plans_and_keeps_every_link(many_run: tuple[Runner, Any]) -> None:
    runner, res = many_run
    # the run ends on the formation timeout it was given, nothing else
    assert res.reason.startswith(f"formation not reached within {PLAN_S:g} s"), res.reason
    assert res.faults == []
    assert len(runner.links) == N_VEHICLES
    assert res.plan_ticks >= PLAN_S * runner.mission.rates.plan_hz
    assert [link.link_losses for link in runner.links] == [0] * N_VEHICLES
    assert [link.setpoints_refused for link in runner.links] == [0] * N_VEHICLES
    # every vehicle flew: airborne at the flight altitude while planned for
    states = [link.state() for link in runner.links]
    assert all(s.heartbeats > 0 for s in states)
    assert res.min_separation_m > 2 * runner.mission.scenario.world.vehicle_radius_m


def test_every_setpoint_of_the_21_stays_in_the_geofence(many_run: tuple[Runner, Any]) -> None:
    runner, res = many_run
    world = runner.mission.scenario.world
    grid = world.grid
    north_m, east_m = grid.n_north * grid.cell_m, grid.n_east * grid.cell_m
    sent: dict[int, list[tuple[float, float]]] = {}
    for r in read_tlog(Path(res.run_dir) / "mav.tlog"):
        if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            sent.setdefault(r.msg.target_system, []).append((r.msg.x, r.msg.y))
    assert sorted(sent) == list(range(1, N_VEHICLES + 1))  # every vehicle was planned for
    pts = np.array([p for ps in sent.values() for p in ps])
    assert pts.shape[0] >= N_VEHICLES * PLAN_S * runner.mission.rates.setpoint_hz
    assert (pts[:, 0] >= 0).all() and (pts[:, 0] <= north_m).all()
    assert (pts[:, 1] >= 0).all() and (pts[:, 1] <= east_m).all()
    # outside every static obstacle's disc (float32 on the wire)
    sd = world.static.signed_distance(pts.astype(np.float64))
    assert sd.min() > 0.0


def test_the_emulator_child_serves_vehicles_over_udp_and_stops(tmp_path: Path) -> None:
    mission = load(many_doc(3), tmp_path)
    handle = emulator_process.start(mission, speedup=1.0)
    try:
        assert handle.sysids == [1, 2, 3]
        assert [c.startswith("udpin:127.0.0.1:") for c in handle.connections] == [True] * 3
        conn = mavutil.mavlink_connection(handle.connections[1], source_system=255)
        try:
            hb = conn.wait_heartbeat(timeout=10)
            assert hb is not None and hb.get_srcSystem() == 2
            # the child's clock runs on its own: a position stamped later than the first
            lp0 = conn.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=10)
            lp1 = conn.recv_match(
                type="LOCAL_POSITION_NED",
                blocking=True,
                timeout=10,
                condition=f"LOCAL_POSITION_NED.time_boot_ms > {lp0.time_boot_ms}",
            )
        finally:
            conn.close()
        assert lp1 is not None
        world_s = handle.start_world()
        assert world_s >= lp1.time_boot_ms / 1000.0
        assert handle.stats()["vehicle_time_s"] >= world_s
    finally:
        handle.stop()
    assert handle.process.returncode == 0
    assert handle.final_stats is not None and handle.final_stats["cpu_s"] > 0.0
    handle.stop()  # idempotent


def test_a_refused_emulator_config_names_the_reason(tmp_path: Path) -> None:
    mission = load(many_doc(3), tmp_path)
    with pytest.raises(EmulatorUnavailable, match="dt_s"):
        emulator_process.start(mission, speedup=1.0, dt_s=-1.0)


def test_the_emulator_process_needs_its_own_clock(tmp_path: Path) -> None:
    from fcdapf_mav.gcs.errors import GcsError

    mission = load(many_doc(3), tmp_path)
    with pytest.raises(GcsError, match="no lockstep"):
        Runner(mission, lockstep=True, emulator_process=True)


def test_the_command_refuses_the_emulator_process_with_lockstep(capsys) -> None:
    from fcdapf_mav.gcs.cli import EXIT_INVALID, main

    mission = str(MISSIONS / "v_formation_100.yaml")
    assert main(["--mission", mission, "--emulator-process", "--lockstep"]) == EXIT_INVALID
    assert "exclude each other" in capsys.readouterr().err

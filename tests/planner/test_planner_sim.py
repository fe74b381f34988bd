"""Offline simulator: the point-mass model's limits, the vehicle-model seam, determinism."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.scenario import scenario_from_mapping
from fcdapf_mav.planner.sim import PointMassModel, PointMassParams, VehicleModel, simulate

DOC = {
    "name": "open",
    "map": {"size_cells": [60, 60]},
    "vehicles": [
        {"name": "lead", "role": "leader", "start_cells": [10, 10], "goal_cells": [40, 40]},
        {"name": "wing", "role": "follower", "start_cells": [50, 10], "goal_cells": [30, 30]},
    ],
    "sim": {"t_max_s": 60.0},
}


def test_point_mass_respects_speed_and_acceleration_limits() -> None:
    model = PointMassModel(
        2, PointMassParams(max_speed_m_s=12.0, max_accel_m_s2=3.0, kp_pos_1_s=1.5)
    )
    model.reset(np.zeros((2, 3)), np.zeros((2, 3)))
    sp = np.array([[1000.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    vff = np.array([[0.0, 50.0, 0.0], [0.0, 0.0, 0.0]])
    prev = np.zeros((2, 3))
    for _ in range(500):
        _, vel = model.step(sp, vff, np.zeros(2), 0.02)
        assert np.all(np.linalg.norm(vel - prev, axis=1) <= 3.0 * 0.02 + 1e-12)
        assert np.all(np.linalg.norm(vel, axis=1) <= 12.0 + 1e-9)
        prev = vel
    assert np.linalg.norm(prev[0]) == pytest.approx(12.0)
    np.testing.assert_allclose(prev[1], 0.0)


def test_point_mass_settles_on_a_fixed_setpoint() -> None:
    model = PointMassModel(1)
    model.reset(np.zeros((1, 3)), np.zeros((1, 3)))
    for _ in range(1000):
        pos, vel = model.step(np.array([[5.0, -3.0, -10.0]]), np.zeros((1, 3)), np.zeros(1), 0.02)
    np.testing.assert_allclose(pos[0], [5.0, -3.0, -10.0], atol=1e-3)
    assert np.linalg.norm(vel) < 1e-3


class TeleportModel:
    """A different vehicle model through the seam: jumps halfway to the setpoint every step."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.steps = 0

    def reset(self, pos_ned_m: np.ndarray, vel_ned_m_s: np.ndarray) -> None:
        self.pos = np.array(pos_ned_m, dtype=float)
        self.vel = np.array(vel_ned_m_s, dtype=float)

    def step(self, setpoint_ned_m, vel_ff_ned_m_s, yaw_rad, dt_s):
        new = self.pos + 0.5 * (setpoint_ned_m - self.pos)
        self.vel = (new - self.pos) / dt_s
        self.pos = new
        self.steps += 1
        return self.pos.copy(), self.vel.copy()

    @property
    def energy_j(self) -> np.ndarray:
        return np.full(self.n, float(self.steps))


def test_a_plugged_in_vehicle_model_is_flown(surface) -> None:
    sc = scenario_from_mapping(DOC)
    model = TeleportModel(2)
    assert isinstance(model, VehicleModel)
    res = simulate(sc, "fcdapf", model=model, surface=surface)
    assert res.exit == "formed"
    np.testing.assert_allclose(res.pos_ned_m[-1, :, :2], sc.goals_ne_m, atol=1.0)
    np.testing.assert_allclose(res.pos_ned_m[:, :, 2], -10.0)
    assert res.energy_j is not None and res.energy_j[0] == model.steps == len(res.t_s) - 1


def test_runs_are_deterministic(surface) -> None:
    sc = scenario_from_mapping(DOC)
    a = simulate(sc, "fcdapf", surface=surface)
    b = simulate(sc, "fcdapf", surface=surface)
    assert a.exit == b.exit == "formed"
    np.testing.assert_array_equal(a.pos_ned_m, b.pos_ned_m)
    np.testing.assert_array_equal(a.status, b.status)
    assert a.ticks == int(a.t_s[-1] / 0.1 + 1e-9) + 1  # a tick every 0.1 s from t = 0


def test_bad_time_step_is_rejected() -> None:
    sc = scenario_from_mapping(DOC)
    bad = replace(sc, sim=replace(sc.sim, dt_s=0.03))  # 0.1 s planner period is not a multiple
    with pytest.raises(PlannerInputError, match="divisor"):
        simulate(bad)


def test_stall_stop_ends_a_trapped_run_without_changing_its_track(missions_dir, surface) -> None:
    from fcdapf_mav.planner.scenario import load_scenario

    sc = load_scenario(missions_dir / "trap_u.yaml")
    long = simulate(sc, "fcd", surface=surface, t_max_s=40.0)  # fcd parks in the cup
    assert long.exit == "timeout"
    stalled = simulate(
        replace(sc, sim=replace(sc.sim, stall_stop_s=5.0)), "fcd", surface=surface, t_max_s=40.0
    )
    assert stalled.exit == "stalled"
    k = stalled.t_s.size
    assert k < long.t_s.size
    np.testing.assert_array_equal(stalled.pos_ned_m, long.pos_ned_m[:k])
    # still for the last 5 s: every velocity component at most 0.05 m/s
    last = stalled.vel_ned_m_s[stalled.t_s >= stalled.t_s[-1] - 5.0]
    assert np.abs(last).max() <= 0.05

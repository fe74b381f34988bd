"""The offline simulator flying the full 12-state model + flight controller (FleetModel)."""

from __future__ import annotations

import numpy as np
import pytest

from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.planner.fleet_model import FleetModel
from fcdapf_mav.planner.metrics import compute_metrics
from fcdapf_mav.planner.scenario import load_scenario
from fcdapf_mav.planner.sim import VehicleModel, simulate


def test_fleet_model_is_a_vehicle_model() -> None:
    assert isinstance(FleetModel(2), VehicleModel)


def test_fleet_model_holds_position_at_reset_and_tracks_a_setpoint() -> None:
    m = FleetModel(2)
    start = np.array([[0.0, 0.0, -10.0], [20.0, 5.0, -10.0]])
    m.reset(start, np.zeros((2, 3)))
    for _ in range(50):  # 1 s of hover at 20 ms steps
        pos, vel = m.step(start, np.zeros((2, 3)), np.zeros(2), 0.02)
    assert np.abs(pos - start).max() < 0.05  # captured from rest without a visible sag
    goal = start + np.array([[5.0, 0.0, 0.0], [0.0, -5.0, 0.0]])
    for _ in range(400):  # 8 s
        pos, vel = m.step(goal, np.zeros((2, 3)), np.full(2, np.nan), 0.02)
    assert np.abs(pos - goal).max() < 0.2
    assert np.abs(vel).max() < 0.2
    # energy: roughly hover power for the 9 s flown (273 W for the default airframe)
    hover_w = 4 * Airframe().k * Airframe().omega_hover ** 3
    assert m.energy_j is not None
    np.testing.assert_allclose(m.energy_j, 9.0 * hover_w, rtol=0.1)


def test_fleet_model_rejects_a_step_that_is_not_a_multiple_of_the_physics_step() -> None:
    m = FleetModel(1)
    m.reset(np.array([[0.0, 0.0, -5.0]]), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="multiple of the physics step"):
        m.step(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1), 0.003)


def test_experiment_1_with_the_full_model_forms_without_collision(surface, missions_dir) -> None:
    scenario = load_scenario(missions_dir / "exp1_static.yaml")
    result = simulate(scenario, "fcdapf_geo", model=FleetModel(scenario.n), surface=surface)
    metrics = compute_metrics(result)
    assert result.exit == "formed"
    assert metrics.vehicle_collisions == 0 and metrics.obstacle_collisions == 0
    assert metrics.ratio >= 1.0  # never faster than the lower bound
    assert metrics.energy_j is not None and np.all(metrics.energy_j > 0)

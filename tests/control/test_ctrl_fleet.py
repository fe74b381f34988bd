"""Fleet contract: validation that never reaches the integrator, parameters, batching, rates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav.control import api, kernel
from fcdapf_mav.control.api import SP_ACC, SP_POS, SP_VEL, SP_YAW, SP_YAW_RATE, Behaviour
from fcdapf_mav.control.errors import (
    BehaviourError,
    ControlParamError,
    SetpointError,
    VehicleIndexError,
)
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.control.params import ControlParams
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.model.dynamics import rk4_step, rotor_power_w
from fcdapf_mav.state import POS, PSI, VE, VN, X, Z

NAN = float("nan")


def _twins(hovering):
    """Two identical hovering vehicles: one gets the bad input, the other is the reference."""
    a = hovering((1.0, 2.0, -10.0))
    b = hovering((1.0, 2.0, -10.0))
    for f in (a, b):
        f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([6.0, 2.0, -12.0]), yaw_rad=0.5)
        f.step(300)
    assert np.array_equal(a.state, b.state)
    return a, b


def test_fleet_satisfies_the_fleetlike_protocol():
    f = Fleet(2)
    for name in [m for m in dir(api.FleetLike) if not m.startswith("_")]:
        assert hasattr(f, name), name
    assert f.n == 2 and f.dt_s == 0.002 and f.t_s == 0.0
    assert f.state.shape == (2, 12) and f.state.dtype == np.float64
    assert f.omega.shape == (2, 4)
    for arr in (f.armed, f.landed, f.behaviour, f.energy_j, f.power_w):
        assert arr.shape == (2,)
    with pytest.raises(ValueError):
        f.state[0, 0] = 1.0  # read-only views
    f.step(7)
    assert f.t_s == pytest.approx(7 * 0.002)


@pytest.mark.parametrize(
    ("flags", "kwargs", "field"),
    [
        (SP_POS, {"pos_ned": np.array([1.0, NAN, -3.0])}, "pos_ned[1]"),
        (SP_POS, {"pos_ned": np.array([1.0, 0.0, math.inf])}, "pos_ned[2]"),
        (SP_POS, {}, "pos_ned"),
        (SP_POS, {"pos_ned": np.array([1.0, 2.0])}, "pos_ned"),
        (SP_VEL, {"vel_ned": np.array([NAN, 0.0, 0.0])}, "vel_ned[0]"),
        (SP_POS | SP_VEL | SP_ACC,
         {"pos_ned": np.zeros(3), "vel_ned": np.zeros(3), "acc_ned": np.array([0, 0, -math.inf])},
         "acc_ned[2]"),
        (SP_POS | SP_YAW, {"pos_ned": np.zeros(3), "yaw_rad": NAN}, "yaw_rad"),
        (SP_VEL | SP_YAW_RATE, {"vel_ned": np.zeros(3)}, "yaw_rate_rad_s"),  # default NaN
        (SP_POS | SP_ACC, {"pos_ned": np.zeros(3), "acc_ned": np.zeros(3)}, "flags"),
        (SP_YAW, {"yaw_rad": 0.0}, "flags"),
        (64, {}, "flags"),
    ],
)  # fmt: skip
def test_bad_setpoints_raise_naming_the_field_and_are_never_integrated(
    hovering, flags, kwargs, field
):
    a, b = _twins(hovering)
    with pytest.raises(SetpointError) as exc:
        a.set_setpoint(0, flags, **kwargs)
    assert exc.value.field == field and field in str(exc.value)
    assert isinstance(exc.value, ValueError)
    a.step(500)
    b.step(500)
    assert np.array_equal(a.state, b.state)


def test_unused_setpoint_fields_may_be_non_finite(hovering):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(
        0, SP_POS, pos_ned=np.array([1.0, 0.0, -10.0]), vel_ned=np.full(3, NAN),
        acc_ned=np.full(3, math.inf), yaw_rad=NAN, yaw_rate_rad_s=NAN,
    )  # fmt: skip
    f.step(2500)
    assert np.isfinite(f.state).all() and abs(f.state[0, X] - 1.0) < 0.05


@pytest.mark.parametrize("value", [NAN, math.inf, -math.inf, -1.0, 1e9, "1.0", None, True])
def test_bad_parameters_raise_naming_the_field_and_are_never_used(hovering, value):
    a, b = _twins(hovering)
    with pytest.raises(ControlParamError) as exc:
        a.set_param("MPC_XY_P", value)
    assert exc.value.name == "MPC_XY_P" and "MPC_XY_P" in str(exc.value)
    assert "[0.0, 10.0]" in str(exc.value)  # says what was expected
    assert a.get_param("MPC_XY_P") == 0.95
    a.step(500)
    b.step(500)
    assert np.array_equal(a.state, b.state)


def test_unknown_and_inconsistent_parameters_are_rejected():
    f = Fleet(1)
    with pytest.raises(ControlParamError, match="MPC_XY_PP"):
        f.set_param("MPC_XY_PP", 1.0)
    with pytest.raises(ControlParamError, match=r"MPC_XY_CRUISE.*MPC_XY_VEL_MAX"):
        f.set_param("MPC_XY_CRUISE", 20.0)
    with pytest.raises(ControlParamError, match=r"MPC_THR_MAX.*hover"):
        f.set_param("MPC_THR_MAX", 0.45)  # the default airframe hovers at 0.5
    with pytest.raises(ControlParamError, match="MPC_TILTMAX_AIR"):
        ControlParams(MPC_TILTMAX_AIR=90.0)


def test_param_names_get_and_set_cover_controlparams():
    f = Fleet(1)
    names = f.param_names()
    assert names == ControlParams.names() and len(names) == len(set(names))
    for name in ("MPC_XY_VEL_MAX", "MPC_XY_CRUISE", "MPC_TILTMAX_AIR", "MIS_TAKEOFF_ALT"):
        assert name in names
    assert f.get_param("MPC_XY_VEL_MAX") == 12.0
    assert f.get_param("MPC_XY_CRUISE") == 5.0
    assert f.get_param("MIS_TAKEOFF_ALT") == 2.5
    f.set_param("MIS_TAKEOFF_ALT", 4.0)
    assert f.get_param("MIS_TAKEOFF_ALT") == 4.0 and f.vehicle_params(0).MIS_TAKEOFF_ALT == 4.0


def test_parameters_can_differ_per_vehicle(hovering):
    f = Fleet(2, pos_ned=[[0.0, 0.0, -10.0], [0.0, 20.0, -10.0]])
    f.set_param("MPC_XY_CRUISE", 2.0, vehicle=1)
    assert f.get_param("MPC_XY_CRUISE", vehicle=0) == 5.0
    assert f.get_param("MPC_XY_CRUISE", vehicle=1) == 2.0
    with pytest.raises(ControlParamError, match="vehicle="):
        f.get_param("MPC_XY_CRUISE")
    for i in range(2):
        f.arm(i)
        f.set_setpoint(i, SP_POS, pos_ned=np.array([150.0, 20.0 * i, -10.0]))
        f.set_behaviour(i, Behaviour.SETPOINT)
    f.step(6000)
    assert abs(f.state[0, VN] - 5.0) < 0.05 and abs(f.state[1, VN] - 2.0) < 0.05
    with pytest.raises(ControlParamError):
        f.set_param("MPC_XY_CRUISE", math.nan, vehicle=0)
    assert f.get_param("MPC_XY_CRUISE", vehicle=0) == 5.0


def test_changing_mpc_xy_cruise_changes_the_speed_of_position_steps(hovering):
    speeds = []
    for cruise in (5.0, 2.0):
        f = hovering((0.0, 0.0, -10.0))
        f.set_setpoint(0, SP_POS, pos_ned=np.array([150.0, 0.0, -10.0]))
        f.step(2000)
        f.set_param("MPC_XY_CRUISE", cruise)  # in flight: acts from the next step
        f.step(4000)
        speeds.append(f.state[0, VN])
    assert abs(speeds[0] - 5.0) < 0.05 and abs(speeds[1] - 2.0) < 0.05


def test_changed_takeoff_altitude_is_used_by_the_next_takeoff():
    f = Fleet(1)
    f.set_param("MIS_TAKEOFF_ALT", 6.0)
    f.arm(0)
    f.set_behaviour(0, Behaviour.TAKEOFF)
    f.step(6000)
    assert abs(-f.state[0, Z] - 6.0) < 0.05


def _scenario(fleet: Fleet, i: int, k: int) -> None:
    """A different flight for vehicle ``i`` (k = its index in the scenario list)."""
    fleet.arm(i)
    if k == 0:
        fleet.set_behaviour(i, Behaviour.TAKEOFF, alt_m=4.0)
    elif k == 1:
        fleet.set_setpoint(i, SP_POS | SP_YAW, pos_ned=np.array([8.0, -3.0, -6.0]), yaw_rad=2.0)
        fleet.set_behaviour(i, Behaviour.SETPOINT)
    elif k == 2:
        fleet.set_setpoint(i, SP_VEL | SP_YAW_RATE, vel_ned=np.array([2, 1, -1.0]),
                           yaw_rate_rad_s=-0.4)  # fmt: skip
        fleet.set_behaviour(i, Behaviour.SETPOINT)
    elif k == 3:
        fleet.set_behaviour(i, Behaviour.LAND)
    else:
        fleet.set_behaviour(i, Behaviour.HOLD)


def test_a_fleet_of_n_equals_n_fleets_of_one():
    starts = [[0, 0, 0], [5, 5, -3.0], [-4, 2, -8.0], [1, 1, -2.0], [3, -3, -5.0]]
    yaws = [0.0, 1.0, -2.0, 0.5, 3.0]
    big = Fleet(5, pos_ned=starts, yaw_rad=yaws)
    singles = [Fleet(1, pos_ned=[p], yaw_rad=[y]) for p, y in zip(starts, yaws, strict=True)]
    for k in range(5):
        _scenario(big, k, k)
        _scenario(singles[k], 0, k)
    for chunk in (1, 7, 500, 2000):  # chunking must not matter either
        big.step(chunk)
        for s in singles:
            s.step(chunk)
    for k, s in enumerate(singles):
        assert np.array_equal(big.state[k], s.state[0]), k
        assert np.array_equal(big.omega[k], s.omega[0])
        assert big.energy_j[k] == s.energy_j[0] and big.landed[k] == s.landed[0]
    assert big.landed[3] and not big.landed[0]


def test_step_chunking_does_not_change_the_flight():
    a = Fleet(1, pos_ned=[[0, 0, -5.0]])
    b = Fleet(1, pos_ned=[[0, 0, -5.0]])
    for f in (a, b):
        _scenario(f, 0, 1)
    a.step(1000)
    for _ in range(1000):
        b.step(1)
    assert np.array_equal(a.state, b.state)


def test_the_integrated_physics_is_the_models_rk4_with_the_commanded_rotor_speeds(hovering):
    # guards against a stale compiled kernel inlining an old model: compare with the NumPy RK4
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([3.0, -2.0, -12.0]), yaw_rad=1.0)
    params = Airframe().packed()
    for _ in range(50):
        x0 = f.state.copy()
        f.step(1)
        expected = rk4_step(x0, f.omega, params, f.dt_s)
        np.testing.assert_allclose(f.state, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(f.power_w, rotor_power_w(f.omega, params), rtol=1e-12)


def test_stale_kernel_is_detected_by_its_source_stamp():
    f = Fleet(1)
    args = (f._x, f._omega, f._power, f._energy, f._armed, f._landed, f._behaviour, f._done,
            f._sp_flags, f._sp, f._home, f._ctl, f._cp, f._ap, f.dt_s, 1, 1)  # fmt: skip
    assert kernel.fleet_step(*args, kernel.DEPS_STAMP + 1) == kernel.STATUS_STALE
    assert kernel.fleet_step(*args, kernel.DEPS_STAMP) == kernel.STATUS_OK


def test_control_rate_must_divide_the_physics_rate():
    assert Fleet(1, dt_s=0.002, control_rate_hz=250.0).control_divisor == 2
    assert Fleet(1, dt_s=0.001, control_rate_hz=250.0).control_divisor == 4
    assert Fleet(1, dt_s=0.002).control_divisor == 1
    for rate in (300.0, 1000.0, 0.0, -5.0, NAN):
        with pytest.raises(ValueError, match="control_rate_hz"):
            Fleet(1, dt_s=0.002, control_rate_hz=rate)
    for dt in (0.0, -0.001, 0.05, NAN):
        with pytest.raises(ValueError, match="dt_s"):
            Fleet(1, dt_s=dt)


def test_a_slower_controller_still_flies_the_step(hovering):
    f = hovering((0.0, 0.0, -10.0), control_rate_hz=100.0)
    assert f.control_divisor == 5
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([10.0, 0.0, -10.0]), yaw_rad=0.0)
    xs = []
    for _ in range(800):
        f.step(5)
        xs.append(f.state[0, X])
    assert max(xs) < 11.0 and abs(xs[-1] - 10.0) < 0.3


def test_bad_indices_behaviours_and_arguments_raise():
    f = Fleet(2)
    for i in (-1, 2, 1.0, True, "0"):
        with pytest.raises(VehicleIndexError):
            f.arm(i)  # type: ignore[arg-type]
    with pytest.raises(BehaviourError, match="behaviour"):
        f.set_behaviour(0, 17)  # type: ignore[arg-type]
    with pytest.raises(BehaviourError, match="alt_m"):
        f.set_behaviour(0, Behaviour.TAKEOFF, alt_m=NAN)
    with pytest.raises(BehaviourError, match="speed"):
        f.set_behaviour(0, Behaviour.LAND, speed=1.0)
    with pytest.raises(ValueError, match="n_steps"):
        f.step(-1)
    with pytest.raises(ValueError, match="down"):
        f.reset(0, [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="pos_ned"):
        Fleet(2, pos_ned=[[0, 0, 0]])
    assert f.behaviour[0] == Behaviour.IDLE  # nothing changed by the failed calls


def test_reset_places_a_vehicle_and_sets_its_home(hovering):
    f = hovering((0.0, 0.0, -10.0))
    f.reset(0, [7.0, -2.0, 0.0], yaw_rad=1.25)
    assert np.array_equal(f.state[0, POS], [7.0, -2.0, 0.0]) and f.state[0, PSI] == 1.25
    assert np.array_equal(f.home_ned[0], [7.0, -2.0, 0.0])
    assert f.landed[0] and not f.armed[0] and f.energy_j[0] == 0.0
    assert np.all(f.state[0, [VN, VE]] == 0.0)

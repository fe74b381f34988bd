"""Mixing inversion with saturation priorities, and the ControlParams dataclass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav.control import cascade, params
from fcdapf_mav.control.errors import ControlParamError
from fcdapf_mav.control.params import ControlParams
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.model.dynamics import body_forces

AF = Airframe()
AP = AF.packed()
SMAX = AF.omega_max**2
W = AF.weight_n


def _forces(s: tuple[float, ...]) -> np.ndarray:
    omega = np.sqrt(np.array([s[:4]]))
    return np.array([v[0] for v in body_forces(omega, AP)])


@pytest.mark.parametrize(
    "demand",
    [(W, 0.0, 0.0, 0.0), (W, 1.0, -0.5, 0.05), (1.3 * W, -2.0, 1.5, -0.1), (0.7 * W, 0, 0, 0.2)],
)
def test_feasible_demands_are_inverted_exactly(demand):
    *s, rp_scale, yaw_scale = cascade.mix(*demand, AP)
    np.testing.assert_allclose(_forces(tuple(s)), demand, rtol=1e-12, atol=1e-12)
    assert rp_scale == 1.0 and yaw_scale == 1.0


def test_yaw_gives_way_first_and_roll_pitch_thrust_stay_exact():
    demand = (W, 1.0, 0.5, 2.0)  # 2 N m of yaw is far beyond what hover thrust leaves
    *s, rp_scale, yaw_scale = cascade.mix(*demand, AP)
    got = _forces(tuple(s))
    np.testing.assert_allclose(got[:3], demand[:3], rtol=1e-12)
    assert 0.0 < yaw_scale < 1.0 and rp_scale == 1.0
    assert math.isclose(got[3], yaw_scale * 2.0, rel_tol=1e-12)
    assert min(s) >= 0.0 and max(s) <= SMAX
    assert max(s) == pytest.approx(SMAX) or min(s) == pytest.approx(0.0, abs=1e-6)


def test_roll_pitch_beyond_authority_are_scaled_together_and_yaw_dropped():
    demand = (W, 20.0, -10.0, 0.1)  # more roll torque than the rotors can give
    *s, rp_scale, yaw_scale = cascade.mix(*demand, AP)
    got = _forces(tuple(s))
    assert 0.0 < rp_scale < 1.0 and yaw_scale < 1e-12
    assert math.isclose(got[1] / got[2], 20.0 / -10.0, rel_tol=1e-12)  # direction kept
    assert math.isclose(got[1], 20.0 * rp_scale, rel_tol=1e-12)
    assert min(s) == pytest.approx(0.0, abs=1e-6) and max(s) == pytest.approx(SMAX)


def test_thrust_is_shifted_to_keep_roll_pitch_near_the_limits():
    # full thrust plus roll: the collective gives way (airmode-like roll/pitch priority)
    *s, rp_scale, _ = cascade.mix(AF.max_thrust_n, 3.0, 0.0, 0.0, AP)
    got = _forces(tuple(s))
    assert rp_scale == 1.0 and math.isclose(got[1], 3.0, rel_tol=1e-12)
    assert got[0] < AF.max_thrust_n and max(s) == pytest.approx(SMAX)
    # zero thrust demand: roll still produced by raising the collective
    *s, _, _ = cascade.mix(0.0, 0.5, 0.0, 0.0, AP)
    assert math.isclose(_forces(tuple(s))[1], 0.5, rel_tol=1e-12) and min(s) >= 0.0


@pytest.mark.parametrize("seed", range(3))
def test_rotor_speeds_are_always_in_range(seed):
    rng = np.random.default_rng(seed)
    for _ in range(2000):
        demand = (rng.uniform(-10, 150), *rng.uniform(-30, 30, 2), rng.uniform(-3, 3))
        *s, rp, yw = cascade.mix(*demand, AP)
        assert min(s) >= 0.0 and max(s) <= SMAX and 0.0 <= rp <= 1.0 and 0.0 <= yw <= 1.0


def test_constrain_xy_gives_the_first_vector_priority():
    assert cascade.constrain_xy(3.0, 0.0, 0.0, 4.0, 10.0) == (3.0, 4.0)
    vx, vy = cascade.constrain_xy(3.0, 0.0, 0.0, 10.0, 5.0)
    assert math.isclose(math.hypot(vx, vy), 5.0) and vx == 3.0  # v1 shortened
    vx, vy = cascade.constrain_xy(6.0, 8.0, 5.0, 5.0, 5.0)
    assert math.isclose(vx, 3.0) and math.isclose(vy, 4.0)  # v0 alone too long: v1 dropped


def test_attitude_from_thrust_direction_and_yaw():
    # level thrust axis and yaw psi: the quaternion of a pure yaw rotation
    q = cascade.attitude_from_thrust_dir(0.0, 0.0, 1.0, 1.0)
    np.testing.assert_allclose(q, cascade.quat_from_euler(0.0, 0.0, 1.0), atol=1e-12)
    # body z axis of the result is the requested one
    bz = np.array([0.3, -0.2, 0.9])
    bz /= np.linalg.norm(bz)
    q = cascade.attitude_from_thrust_dir(*bz, -2.0)
    np.testing.assert_allclose(cascade.quat_dcm_z(q), bz, atol=1e-12)


def test_defaults_are_px4s_where_px4_has_them():
    p = ControlParams()
    assert (p.MPC_XY_VEL_MAX, p.MPC_XY_CRUISE, p.MPC_Z_VEL_MAX_UP, p.MPC_Z_VEL_MAX_DN) == (
        12.0, 5.0, 3.0, 1.0,
    )  # fmt: skip
    assert (p.MPC_XY_P, p.MPC_XY_VEL_P_ACC, p.MPC_Z_P, p.MPC_Z_VEL_P_ACC) == (0.95, 1.8, 1.0, 4.0)
    assert (p.MC_ROLL_P, p.MC_YAW_P, p.MPC_TKO_SPEED, p.MPC_LAND_SPEED) == (6.5, 2.8, 1.5, 0.7)
    assert (p.MIS_TAKEOFF_ALT, p.RTL_RETURN_ALT, p.MPC_THR_MIN) == (2.5, 60.0, 0.12)
    assert p.MPC_TILTMAX_AIR == 35.0  # this project's default (PX4: 45)


def test_packed_layout_and_units():
    p = ControlParams()
    v = p.packed()
    assert v.shape == (params.N_CP,) and v.dtype == np.float64
    assert v[params.CP_MPC_XY_P] == 0.95
    assert math.isclose(v[params.CP_MPC_TILTMAX_AIR], math.radians(35.0))
    assert math.isclose(v[params.CP_MC_YAWRATE_MAX], math.radians(200.0))
    assert v[params.CP_LAYOUT] == params.LAYOUT_ID
    for i, name in enumerate(ControlParams.names()):
        assert getattr(params, f"CP_{name}") == i


def test_replace_validates_and_keeps_the_original():
    p = ControlParams()
    q = p.replace(MPC_XY_CRUISE=3.0, MIS_TAKEOFF_ALT=np.float64(5.0))
    assert q.MPC_XY_CRUISE == 3.0 and q.MIS_TAKEOFF_ALT == 5.0 and p.MPC_XY_CRUISE == 5.0
    with pytest.raises(ControlParamError) as exc:
        p.replace(MPC_Z_VEL_MAX_UP=float("nan"))
    err = exc.value
    assert err.name == "MPC_Z_VEL_MAX_UP" and math.isnan(err.value)
    assert "m/s" in str(err) and "[0.1, 15.0]" in str(err)
    with pytest.raises(ControlParamError, match=r"MPC_LAND_SPEED.*MPC_Z_VEL_MAX_DN"):
        p.replace(MPC_LAND_SPEED=2.0)
    with pytest.raises(ControlParamError, match="MPC_THR_MIN"):
        p.replace(MPC_THR_MIN=0.5, MPC_THR_MAX=0.4)
    assert ControlParams.unit("MPC_TILTMAX_AIR") == "deg"
    assert ControlParams.bounds("MPC_XY_P") == (0.0, 10.0)
    with pytest.raises(ValueError):
        ControlParams.unit("NOPE")

"""The 12-state model, eqs (1)-(12): analytic cases, signs, integrator order, kernel agreement."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fcdapf_mav.model.airframe import PK_ARM, PK_B, PK_JXX, PK_JYY, PK_JZZ, PK_K, Airframe
from fcdapf_mav.model.dynamics import derivatives, rk4_fleet, rk4_step, rotor_power_w
from fcdapf_mav.state import NX, PHI, POS, PSI, THETA, VD, VE, VN, P, Q, R, Z, fleet_state

AF = Airframe()
PARAMS = AF.packed()
DT = 0.002


def _hover_omega(n: int) -> np.ndarray:
    return np.full((n, 4), AF.omega_hover)


def test_hover_speed_matches_corke_parameters() -> None:
    # b = Ct rho pi r^4, M g = 4 b w^2  ->  about 861 rad/s for the default airframe.
    b = 0.0048 * 1.184 * math.pi * 0.165**4
    assert AF.b == pytest.approx(b, rel=1e-12)
    assert AF.omega_hover == pytest.approx(math.sqrt(4.0 * 9.81 / (4 * b)), rel=1e-12)
    assert 855.0 < AF.omega_hover < 866.0
    assert AF.omega_max == pytest.approx(AF.omega_hover * math.sqrt(2.0))


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_hover_stays_put_for_ten_seconds(kernel: str) -> None:
    x0 = fleet_state(3)
    x0[:, POS] = [[0.0, 0.0, -10.0], [5.0, -3.0, -20.0], [-7.0, 2.0, -1.0]]
    x0[:, PSI] = [0.0, 1.0, -2.5]  # yaw must not matter at level hover
    x = x0.copy()
    steps = int(10.0 / DT)
    if kernel == "numba":
        rk4_fleet(x, _hover_omega(3), PARAMS, DT, steps)
    else:
        for _ in range(steps):
            x = rk4_step(x, _hover_omega(3), PARAMS, DT)
    assert np.max(np.abs(x - x0)) < 1e-6


def test_free_fall_follows_g_t_squared() -> None:
    x = fleet_state(2)
    x[:, Z] = [-100.0, -50.0]
    z0 = x[:, Z].copy()
    t = 3.0
    rk4_fleet(x, np.zeros((2, 4)), PARAMS, DT, round(t / DT))
    np.testing.assert_allclose(x[:, Z], z0 + 0.5 * AF.gravity_m_s2 * t**2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(x[:, VD], AF.gravity_m_s2 * t, rtol=0, atol=1e-9)
    assert np.all(x[:, [VN, VE, PHI, THETA, PSI, P, Q, R]] == 0.0)


@pytest.mark.parametrize(
    ("rotor_up", "rotor_down", "axis", "sign", "moment"),
    [
        # left rotor (4) faster than right (2): roll right, positive p (eq. 10, plus form)
        ((3,), (1,), P, +1, "arm"),
        ((1,), (3,), P, -1, "arm"),
        # front rotor (1) faster than rear (3): nose up, positive q (eq. 11, plus form)
        ((0,), (2,), Q, +1, "arm"),
        ((2,), (0,), Q, -1, "arm"),
        # counter-clockwise pair (2, 4) faster than clockwise (1, 3): yaw right, positive r (eq. 12)
        ((1, 3), (0, 2), R, +1, "drag"),
        ((0, 2), (1, 3), R, -1, "drag"),
    ],
)
def test_rotor_difference_gives_the_angular_acceleration_of_eqs_10_to_12(
    rotor_up: tuple[int, ...], rotor_down: tuple[int, ...], axis: int, sign: int, moment: str
) -> None:
    # shift the squared speeds by +-delta so total thrust and the other torques stay exactly put
    delta = 0.1 * AF.omega_hover**2
    squares = np.full((1, 4), AF.omega_hover**2)
    squares[0, list(rotor_up)] += delta
    squares[0, list(rotor_down)] -= delta
    omega = np.sqrt(squares)
    ds = 2.0 * delta * len(rotor_up)
    inertia = {P: PARAMS[PK_JXX], Q: PARAMS[PK_JYY], R: PARAMS[PK_JZZ]}[axis]
    coeff = PARAMS[PK_ARM] * PARAMS[PK_B] if moment == "arm" else PARAMS[PK_K]
    dx = derivatives(fleet_state(1), omega, PARAMS)[0]
    assert dx[axis] == pytest.approx(sign * coeff * ds / inertia, rel=1e-12)
    others = [a for a in (P, Q, R) if a != axis]
    assert np.all(np.abs(dx[others]) < 1e-9)
    # pure differential: total thrust unchanged, no force at level attitude
    assert np.all(np.abs(dx[[VN, VE, VD]]) < 1e-9)


def test_gyroscopic_coupling_signs_follow_euler_equations() -> None:
    af = Airframe(jxx_kg_m2=0.05, jyy_kg_m2=0.08, jzz_kg_m2=0.12)
    x = fleet_state(1)
    x[0, [P, Q, R]] = [1.0, 2.0, 3.0]
    dx = derivatives(x, np.full((1, 4), af.omega_hover), af.packed())[0]
    jx, jy, jz = 0.05, 0.08, 0.12
    assert dx[P] == pytest.approx((jy - jz) / jx * 2.0 * 3.0)
    assert dx[Q] == pytest.approx((jz - jx) / jy * 1.0 * 3.0)
    assert dx[R] == pytest.approx((jx - jy) / jz * 1.0 * 2.0)


def test_tilted_thrust_accelerates_along_the_tilt() -> None:
    x = fleet_state(1)
    x[0, THETA] = -0.2  # nose down in NED (negative pitch) -> accelerate north
    x[0, PSI] = math.pi / 2  # facing east -> accelerate east instead
    dx = derivatives(x, _hover_omega(1), PARAMS)[0]
    a = AF.gravity_m_s2  # hover thrust / mass
    assert dx[VE] == pytest.approx(a * math.sin(0.2), rel=1e-12)
    assert abs(dx[VN]) < 1e-12
    # eq. (9) corrected: vertical component is T cos(phi) cos(theta)
    assert dx[VD] == pytest.approx(AF.gravity_m_s2 - a * math.cos(0.2), rel=1e-12)


def _rich_motion(dt: float, t_end: float = 1.0) -> np.ndarray:
    x = fleet_state(1)
    x[0, [PHI, THETA, PSI]] = [0.3, -0.2, 0.5]
    x[0, [P, Q, R]] = [0.5, -0.7, 0.9]
    x[0, [VN, VE, VD]] = [1.0, -2.0, 0.5]
    omega = np.array([[900.0, 850.0, 830.0, 880.0]])
    n = round(t_end / dt)
    rk4_fleet(x, omega, PARAMS, dt, n)
    return x[0]


def test_rk4_is_fourth_order() -> None:
    ref = _rich_motion(1e-4)
    e1 = np.linalg.norm(_rich_motion(0.02) - ref)
    e2 = np.linalg.norm(_rich_motion(0.01) - ref)
    e3 = np.linalg.norm(_rich_motion(0.005) - ref)
    assert 14.0 < e1 / e2 < 18.0
    assert 14.0 < e2 / e3 < 18.0


def test_compiled_kernel_matches_numpy_reference_for_a_fleet() -> None:
    rng = np.random.default_rng(1)
    x0 = rng.normal(scale=0.4, size=(64, NX))
    omega = rng.uniform(0.0, AF.omega_max, size=(64, 4))
    expected = x0.copy()
    for _ in range(25):
        expected = rk4_step(expected, omega, PARAMS, DT)
    got = x0.copy()
    rk4_fleet(got, omega, PARAMS, DT, 25)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    # one-by-one equals batched
    for i in range(0, 64, 13):
        single = x0[i : i + 1].copy()
        rk4_fleet(single, omega[i : i + 1], PARAMS, DT, 25)
        np.testing.assert_array_equal(single[0], got[i])


def test_rotor_power_is_drag_torque_times_speed() -> None:
    omega = np.array([[AF.omega_hover] * 4, [100.0, 200.0, 300.0, -400.0]])
    power = rotor_power_w(omega, PARAMS)
    assert power[0] == pytest.approx(4 * AF.k * AF.omega_hover**3)
    assert power[1] == pytest.approx(AF.k * (100.0**3 + 200.0**3 + 300.0**3 + 400.0**3))
    # hover power of Corke's 4 kg quadrotor: a few hundred watts
    assert 200.0 < power[0] < 400.0

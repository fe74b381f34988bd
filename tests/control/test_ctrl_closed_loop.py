"""Closed loop: the cascade flying the 12-state model."""

from __future__ import annotations

import math

import numpy as np

from fcdapf_mav.control.api import SP_ACC, SP_POS, SP_VEL, SP_YAW, SP_YAW_RATE
from fcdapf_mav.control.params import ControlParams
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.state import PHI, POS, PSI, THETA, VD, VE, VN, R, X, Y, Z

OMEGA_MAX = Airframe().omega_max


def _settling_time(t: np.ndarray, err: np.ndarray, band: float) -> float:
    outside = np.nonzero(np.abs(err) > band)[0]
    return 0.0 if outside.size == 0 else float(t[outside[-1]])


def test_ten_metre_horizontal_step_settles_within_half_a_metre_in_under_8_s(hovering, record):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([10.0, 0.0, -10.0]), yaw_rad=0.0)
    r = record(f, 12.0)
    x = r["x"][:, 0]
    settle = _settling_time(r["t"], x[:, X] - 10.0, 0.5)
    overshoot = (x[:, X].max() - 10.0) / 10.0
    assert settle < 8.0  # measured 3.3 s
    assert overshoot < 0.10  # measured 4.4 %
    assert np.abs(x[:, Y]).max() < 1e-6 and np.abs(x[:, Z] + 10.0).max() < 0.1
    # the step is taken at the cruise speed and within the horizontal acceleration limit
    assert np.hypot(x[:, VN], x[:, VE]).max() < 5.0 * 1.05
    assert np.abs(x[-1, X] - 10.0) < 0.2


def test_five_metre_climb_at_the_climb_rate_limit(hovering, record):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([0.0, 0.0, -15.0]), yaw_rad=0.0)
    r = record(f, 8.0)
    x = r["x"][:, 0]
    assert _settling_time(r["t"], x[:, Z] + 15.0, 0.25) < 4.0  # measured 3.2 s
    assert 15.0 - 0.05 < -x[:, Z].min() < 15.0 + 0.1  # reaches 15 m without real overshoot
    climb = -x[:, VD]
    assert 2.9 < climb.max() < 3.0 * 1.05  # reaches MPC_Z_VEL_MAX_UP, barely exceeds it
    assert np.abs(x[:, POS][:, :2]).max() < 1e-6


def test_five_metre_descent_respects_the_descent_rate_limit(hovering, record):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([0.0, 0.0, -5.0]), yaw_rad=0.0)
    r = record(f, 9.0)
    x = r["x"][:, 0]
    assert 0.95 < x[:, VD].max() < 1.0 * 1.1  # MPC_Z_VEL_MAX_DN = 1 m/s
    assert _settling_time(r["t"], x[:, Z] + 5.0, 0.25) < 6.0
    assert x[:, Z].max() < -5.0 + 0.05


def test_ninety_degree_yaw_turn(hovering, record):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([0.0, 0.0, -10.0]), yaw_rad=math.pi / 2)
    r = record(f, 6.0)
    x = r["x"][:, 0]
    err = x[:, PSI] - math.pi / 2
    assert _settling_time(r["t"], err, math.radians(2.0)) < 3.0  # measured 2.3 s
    assert err.max() < math.radians(2.0)  # no overshoot beyond 2 deg
    # the yaw rate from a yaw error is limited by MPC_YAWRAUTO_MAX (45 deg/s)
    assert np.abs(x[:, R]).max() < math.radians(45.0) * 1.05
    # position and tilt unaffected: roll/pitch win over yaw in the mixer
    assert np.abs(x[:, POS] - [0.0, 0.0, -10.0]).max() < 0.01
    assert np.abs(x[:, [PHI, THETA]]).max() < math.radians(0.5)


def _circle(t: float, radius: float, speed: float) -> tuple[np.ndarray, ...]:
    w = speed / radius
    pos = np.array([radius * math.cos(w * t) - radius, radius * math.sin(w * t), -10.0])
    vel = np.array([-speed * math.sin(w * t), speed * math.cos(w * t), 0.0])
    acc = np.array([-speed * w * math.cos(w * t), -speed * w * math.sin(w * t), 0.0])
    return pos, vel, acc


def _fly_circle(f, use_acc: bool) -> np.ndarray:
    errors = []
    period_steps = 10  # the setpoint is re-sent at 50 Hz, as an offboard stream would
    for k in range(int(25.0 / (f.dt_s * period_steps))):
        t = k * period_steps * f.dt_s
        pos, vel, acc = _circle(t, 5.0, 2.0)
        if use_acc:
            f.set_setpoint(0, SP_POS | SP_VEL | SP_ACC, pos_ned=pos, vel_ned=vel, acc_ned=acc)
        else:
            f.set_setpoint(0, SP_POS | SP_VEL, pos_ned=pos, vel_ned=vel)
        f.step(period_steps)
        ref, _, _ = _circle(t + period_steps * f.dt_s, 5.0, 2.0)
        errors.append(np.linalg.norm(f.state[0, POS] - ref))
    return np.array(errors)


def test_tracking_a_circle_at_two_metres_per_second(hovering):
    with_ff = _fly_circle(hovering((0.0, 0.0, -10.0)), use_acc=True)
    without = _fly_circle(hovering((0.0, 0.0, -10.0)), use_acc=False)
    steady = slice(250, None)  # after 5 s
    assert with_ff[steady].max() < 0.25  # measured 0.19 m
    assert with_ff[steady].mean() < 0.12
    assert without[steady].max() < 0.6  # velocity feed-forward only: measured 0.52 m
    assert with_ff[steady].mean() < without[steady].mean()


def test_velocity_setpoints_are_limited_horizontally_and_vertically(hovering, record):
    # (setpoint, axis, limit, tolerated transient overshoot of the PI velocity loop)
    cases = [
        (np.array([30.0, 0.0, 0.0]), "xy", 12.0, 0.03),  # MPC_XY_VEL_MAX
        (np.array([20.0, 20.0, 0.0]), "xy", 12.0, 0.03),  # the limit is on the norm
        (np.array([0.0, 0.0, -10.0]), "up", 3.0, 0.05),  # MPC_Z_VEL_MAX_UP
        (np.array([0.0, 0.0, 10.0]), "down", 1.0, 0.08),  # MPC_Z_VEL_MAX_DN
    ]
    for vel, axis, limit, overshoot in cases:
        f = hovering((0.0, 0.0, -200.0))
        f.set_setpoint(0, SP_VEL | SP_YAW, vel_ned=vel, yaw_rad=0.0)
        x = record(f, 20.0)["x"][:, 0]
        if axis == "xy":
            speed = np.hypot(x[:, VN], x[:, VE])
            direction = np.arctan2(x[-1, VE], x[-1, VN])
            assert math.isclose(direction, math.atan2(vel[1], vel[0]), abs_tol=1e-3)
        else:
            speed = -x[:, VD] if axis == "up" else x[:, VD]
        assert speed.max() < limit * (1.0 + overshoot), (vel, speed.max())
        # the PI's slow integral mode (I/P = 0.22 1/s) makes the last percent take a while
        assert abs(speed[-1] - limit) < 0.005 * limit, (vel, speed[-1])


def test_position_setpoints_fly_at_cruise_speed_and_feed_forward_at_max_speed(hovering, record):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_POS, pos_ned=np.array([200.0, 0.0, -10.0]))
    x = record(f, 20.0)["x"][:, 0]
    assert abs(x[-1, VN] - 5.0) < 0.05 and x[:, VN].max() < 5.0 * 1.06  # MPC_XY_CRUISE
    # a moving position setpoint with velocity feed-forward is followed beyond the cruise speed
    f = hovering((0.0, 0.0, -10.0))
    for k in range(500):  # 10 s at 50 Hz, the target moving north at 8 m/s
        target = np.array([8.0 * k * 0.02, 0.0, -10.0])
        f.set_setpoint(0, SP_POS | SP_VEL, pos_ned=target, vel_ned=np.array([8.0, 0.0, 0.0]))
        f.step(10)
    assert abs(f.state[0, VN] - 8.0) < 0.05
    assert abs(f.state[0, X] - target[0]) < 0.6  # lag behind the last target sent


def test_acceleration_setpoint_is_followed_and_limited(hovering, record):
    f = hovering((0.0, 0.0, -50.0))
    f.set_setpoint(0, SP_ACC | SP_YAW, acc_ned=np.array([1.0, 0.0, 0.0]), yaw_rad=0.0)
    x = record(f, 2.0)["x"][:, 0]
    assert math.isclose(x[-1, VN] - x[len(x) // 2, VN], 1.0 * 1.0, rel_tol=0.05)
    f = hovering((0.0, 0.0, -50.0))
    f.set_setpoint(0, SP_ACC | SP_YAW, acc_ned=np.array([0.0, 50.0, 0.0]), yaw_rad=0.0)
    x = record(f, 2.0)["x"][:, 0]
    accel = (x[-1, VE] - x[len(x) // 2, VE]) / 1.0
    assert math.isclose(accel, 3.0, rel_tol=0.05)  # MPC_ACC_HOR


def test_yaw_rate_setpoint_turns_at_that_rate(hovering, record):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_VEL | SP_YAW_RATE, vel_ned=np.zeros(3), yaw_rate_rad_s=0.5)
    x = record(f, 4.0)["x"][:, 0]
    assert abs(x[-1, R] - 0.5) < 0.01
    # then neither yaw nor yaw rate: the heading reached is held
    f.set_setpoint(0, SP_VEL, vel_ned=np.zeros(3))
    f.step(1500)
    psi_hold = f.state[0, PSI]
    f.step(1000)
    assert abs(f.state[0, PSI] - psi_hold) < 1e-3 and abs(f.state[0, R]) < 1e-3


def test_rotor_speeds_stay_within_their_limits_in_an_aggressive_manoeuvre(hovering, record):
    params = ControlParams(MPC_ACC_HOR=15.0, MPC_ACC_UP_MAX=15.0, MPC_TILTMAX_AIR=60.0)
    f = hovering((0.0, 0.0, -50.0), params=params)
    f.set_setpoint(
        0, SP_POS | SP_VEL | SP_YAW, pos_ned=np.array([-30.0, 40.0, -80.0]),
        vel_ned=np.array([-12.0, 12.0, -3.0]), yaw_rad=3.0,
    )  # fmt: skip
    r = record(f, 8.0, every=1)
    w = r["omega"][:, 0]
    assert w.min() >= 0.0 and w.max() <= OMEGA_MAX
    assert w.max() > OMEGA_MAX * 0.999  # the manoeuvre does saturate
    assert np.isfinite(r["x"]).all()
    tilt = np.arccos(np.cos(r["x"][:, 0, PHI]) * np.cos(r["x"][:, 0, THETA]))
    assert tilt.max() < math.radians(60.0 + 10.0)

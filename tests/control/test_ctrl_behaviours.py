"""TAKEOFF, HOLD, LAND, RTL, IDLE and arming: controller-level AUTO modes and the land detector."""

from __future__ import annotations

import math

import numpy as np

from fcdapf_mav.control.api import SP_POS, SP_VEL, SP_YAW, Behaviour
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.state import POS, PSI, VD, VN, X, Y, Z

AF = Airframe()


def _first(mask: np.ndarray) -> int:
    idx = np.nonzero(mask)[0]
    assert idx.size, "condition never became true"
    return int(idx[0])


def test_vehicles_start_landed_disarmed_and_idle():
    f = Fleet(3, pos_ned=[[0, 0, 0], [5, 0, 0], [0, 5, -20.0]])
    assert f.landed.tolist() == [True, True, False]
    assert not f.armed.any() and (f.behaviour == Behaviour.IDLE).all()
    f.step(100)
    assert np.all(f.state[:2] == Fleet(2, pos_ned=[[0, 0, 0], [5, 0, 0]]).state)  # sitting still
    assert f.state[2, Z] > -20.0  # the disarmed one in the air falls
    assert np.all(f.omega == 0.0) and np.all(f.energy_j == 0.0)


def test_armed_idle_keeps_rotors_stopped_and_the_vehicle_on_the_ground():
    f = Fleet(1)
    f.arm(0)
    f.step(500)
    assert np.all(f.omega == 0.0) and np.all(f.state == 0.0) and f.landed[0]


def test_takeoff_climbs_at_takeoff_speed_to_mis_takeoff_alt_and_holds(record):
    f = Fleet(1, pos_ned=[[3.0, -4.0, 0.0]], yaw_rad=[0.7])
    f.arm(0)
    f.set_behaviour(0, Behaviour.TAKEOFF)
    r = record(f, 10.0)
    x = r["x"][:, 0]
    alt = -x[:, Z]
    assert not r["landed"][-1, 0]
    assert abs(alt[-1] - 2.5) < 0.02  # MIS_TAKEOFF_ALT
    assert alt.max() < 2.5 + 0.1
    assert -x[:, VD].min() < 1.5 * 1.06  # MPC_TKO_SPEED
    assert np.abs(x[:, POS][:, :2] - [3.0, -4.0]).max() < 0.01  # vertical
    assert np.abs(x[:, PSI] - 0.7).max() < 1e-3
    # done once within NAV_MC_ALT_RAD (0.8 m) of the target; it stays TAKEOFF and holds
    k = _first(r["done"][:, 0])
    assert abs(alt[k] - (2.5 - 0.8)) < 0.05
    assert f.behaviour[0] == Behaviour.TAKEOFF


def test_takeoff_to_a_given_altitude(record):
    f = Fleet(1)
    f.arm(0)
    f.set_behaviour(0, Behaviour.TAKEOFF, alt_m=10.0)
    r = record(f, 12.0)
    alt = -r["x"][:, 0, Z]
    assert abs(alt[-1] - 10.0) < 0.05
    # a climb of 10 m at 1.5 m/s takes over 6 s
    assert 6.0 < r["t"][_first(alt > 9.5)] < 8.0


def test_behaviour_chosen_while_disarmed_starts_on_arming(record):
    f = Fleet(1)
    f.set_behaviour(0, Behaviour.TAKEOFF)
    f.step(500)
    assert np.all(f.state == 0.0)  # nothing happens disarmed
    f.arm(0)
    r = record(f, 8.0)
    assert abs(-r["x"][-1, 0, Z] - 2.5) < 0.05


def test_land_descends_at_land_speed_detects_landed_and_spools_down(hovering, record):
    f = hovering((2.0, 1.0, -4.0))
    f.set_behaviour(0, Behaviour.LAND)
    r = record(f, 10.0)
    x = r["x"][:, 0]
    k = _first(r["landed"][:, 0])
    touchdown = _first(x[:, Z] >= 0.0)
    # descent at MPC_LAND_SPEED (below MPC_LAND_ALT2), touchdown, then LNDMC_TRIG_TIME
    assert 0.95 * 0.7 < x[:touchdown, VD].max() < 0.7 * 1.1  # PI transient: 8 %
    assert 5.0 < r["t"][touchdown] < 7.5
    assert 0.95 < r["t"][k] - r["t"][touchdown] < 1.2
    assert r["done"][-1, 0] and f.landed[0] and f.armed[0]
    assert np.abs(x[:, POS][:, :2] - [2.0, 1.0]).max() < 0.01
    # landed: minimum thrust (MPC_THR_MIN of the maximum), sitting still
    w_spool = AF.omega_max * math.sqrt(0.12)
    np.testing.assert_allclose(f.omega[0], w_spool, rtol=1e-9)
    before = f.state.copy()
    f.step(500)
    assert np.array_equal(f.state, before)
    # disarm (what PX4 does after COM_DISARM_LAND): rotors stop, IDLE
    f.disarm(0)
    f.step(1)
    assert np.all(f.omega == 0.0) and f.behaviour[0] == Behaviour.IDLE and f.landed[0]


def test_land_from_high_up_descends_fast_first(hovering, record):
    f = hovering((0.0, 0.0, -30.0))
    f.set_behaviour(0, Behaviour.LAND)
    r = record(f, 40.0)
    x = r["x"][:, 0]
    high = -x[:, Z] > 11.0
    low = -x[:, Z] < 4.5
    assert abs(x[high, VD][-1] - 1.0) < 0.02  # MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1
    assert abs(x[low & (x[:, Z] < -0.5), VD][-1] - 0.7) < 0.02  # MPC_LAND_SPEED below ALT2
    assert r["landed"][-1, 0]


def test_rtl_climbs_returns_home_and_lands(record):
    f = Fleet(1, pos_ned=[[-5.0, 8.0, 0.0]])
    f.set_param("RTL_RETURN_ALT", 15.0)
    f.arm(0)
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([35.0, 38.0, -8.0]), yaw_rad=0.0)
    f.set_behaviour(0, Behaviour.SETPOINT)
    f.step(10_000)
    assert np.linalg.norm(f.state[0, POS] - [35.0, 38.0, -8.0]) < 0.2
    f.set_behaviour(0, Behaviour.RTL)
    r = record(f, 45.0)
    x = r["x"][:, 0]
    k = _first(r["landed"][:, 0])
    alt = -x[:, Z]
    assert 14.9 < alt.max() < 15.2  # climbed to RTL_RETURN_ALT before returning
    reach = _first(alt > 14.2)
    dist0 = np.hypot(x[:reach, X] + 5.0, x[:reach, Y] - 8.0)
    assert dist0.max() - dist0.min() < 0.3  # vertical climb first
    assert np.hypot(x[k, X] + 5.0, x[k, Y] - 8.0) < 0.2  # landed at home
    assert r["done"][-1, 0] and f.behaviour[0] == Behaviour.RTL
    assert np.hypot(x[:, VN], x[:, 7]).max() < 5.0 * 1.06  # at MPC_XY_CRUISE


def test_rtl_above_return_altitude_returns_at_its_altitude(hovering, record):
    f = hovering((0.0, 0.0, -30.0))  # home is (0, 0) on the ground below
    f.set_setpoint(0, SP_POS, pos_ned=np.array([40.0, 0.0, -30.0]))
    f.step(8000)
    f.set_behaviour(0, Behaviour.RTL, return_alt_m=10.0)
    r = record(f, 60.0)
    x = r["x"][:, 0]
    returning = np.hypot(x[:, X], x[:, Y]) > 10.0  # NAV_ACC_RAD: then it descends
    assert returning[:100].all() and not returning[-1]
    assert np.abs(x[returning, Z] + 30.0).max() < 0.2
    assert r["landed"][-1, 0] and np.hypot(x[-1, X], x[-1, Y]) < 0.1


def test_hold_holds_the_position_captured_on_entry(hovering, record):
    f = hovering((0.0, 0.0, -10.0))
    f.set_setpoint(0, SP_VEL | SP_YAW, vel_ned=np.array([4.0, 0.0, 0.0]), yaw_rad=0.0)
    f.step(3000)
    entry = f.state[0, POS].copy()
    f.set_behaviour(0, Behaviour.HOLD)
    r = record(f, 15.0)
    x = r["x"][:, 0]
    assert np.linalg.norm(x[-1, POS] - entry) < 0.1
    assert x[:, X].max() - entry[0] < 5.0  # brakes from 4 m/s within MPC_ACC_HOR


def test_setpoint_without_any_setpoint_holds(hovering):
    f = Fleet(1, pos_ned=[[0.0, 0.0, -10.0]])
    f.arm(0)
    f.set_behaviour(0, Behaviour.SETPOINT)
    f.step(2500)
    assert np.linalg.norm(f.state[0, POS] - [0.0, 0.0, -10.0]) < 0.05


def test_disarm_in_flight_falls_and_lands_hard():
    f = Fleet(1, pos_ned=[[0.0, 0.0, -5.0]])
    f.arm(0)
    f.set_behaviour(0, Behaviour.HOLD)
    f.step(500)
    f.disarm(0)
    t_fall = math.sqrt(2 * 5.0 / AF.gravity_m_s2)
    f.step(round(0.9 * t_fall / f.dt_s))
    assert not f.landed[0] and f.state[0, Z] < 0.0
    f.step(round(0.2 * t_fall / f.dt_s))
    assert f.landed[0] and f.state[0, Z] == 0.0 and np.all(f.state[0, 6:] == 0.0)


def test_setpoint_below_the_ground_lands_the_vehicle(hovering, record):
    f = hovering((0.0, 0.0, -2.0))
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([0.0, 0.0, 1.0]), yaw_rad=0.0)
    r = record(f, 6.0)
    assert r["landed"][-1, 0] and np.all(r["x"][:, 0, Z] <= 0.0)
    # and a setpoint above takes it off again
    f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array([0.0, 0.0, -3.0]), yaw_rad=0.0)
    r = record(f, 6.0)
    assert not r["landed"][-1, 0] and abs(r["x"][-1, 0, Z] + 3.0) < 0.05


def test_energy_is_the_integral_of_rotor_power(hovering):
    f = hovering((0.0, 0.0, -10.0))
    e0 = f.energy_j[0]
    f.step(5000)
    p_hover = 4.0 * AF.k * AF.omega_hover**3
    assert math.isclose(f.power_w[0], p_hover, rel_tol=1e-6)
    assert math.isclose(f.energy_j[0] - e0, p_hover * 10.0, rel_tol=1e-6)


def test_rtl_goes_to_a_home_moved_with_set_home(hovering, record):
    f = hovering((0.0, 0.0, -12.0))
    f.set_home(0, [25.0, -15.0, -3.0])  # down is ignored: home is on the ground
    assert np.array_equal(f.home_ned[0], [25.0, -15.0, 0.0])
    f.set_param("NAV_ACC_RAD", 1.0)
    f.set_behaviour(0, Behaviour.RTL, return_alt_m=12.0)
    r = record(f, 30.0)
    assert r["landed"][-1, 0]
    assert np.hypot(f.state[0, X] - 25.0, f.state[0, Y] + 15.0) < 0.1

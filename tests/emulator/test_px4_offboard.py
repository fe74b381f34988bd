"""PX4 offboard: no OFFBOARD without a stream, loss failsafe timing in vehicle time (lockstep
clock), frames and type masks, the POSITION_TARGET_LOCAL_NED echo (behaviour measured on PX4 SITL,
pinned by tests/sitl/test_conformance_px4.py)."""

from __future__ import annotations

import math
import struct

import pytest

from fcdapf_mav.emulator import modes

ACCEPTED, TEMP_REJECTED = 0, 1
POS_YAW = 0x09F8  # MAVSDK set_position_ned
VEL_YAW = 0x09C7  # velocity + yaw


def _stream(c, emu, seconds, x=0.0, y=0.0, z=-3.0, hz=20.0, **kw):
    """Send setpoints at ``hz`` of vehicle time for ``seconds`` (lockstep)."""
    for _ in range(round(seconds * hz)):
        c.position_target(x, y, z, **kw)
        emu.advance(1.0 / hz)
        c.drain()


def _fly_offboard(emulated_vehicles, client_factory, **params):
    fleet = emulated_vehicles(n=1, clock="manual", params=params)
    emu = fleet.emulator
    c = client_factory(fleet.connection_strings[0])
    emu.advance(2.5)  # boot
    c.heartbeat()
    assert c.command(400, 1) == ACCEPTED  # arm in Hold
    # armed without a setpoint stream: PX4 acks OFFBOARD but stays in Hold
    assert c.set_mode_px4(6) == ACCEPTED
    emu.advance(0.1)
    assert emu.vehicle_status(0).mode == "AUTO.LOITER"
    _stream(c, emu, 0.5)
    assert c.set_mode_px4(6) == ACCEPTED
    _stream(c, emu, 6.0)
    st = emu.vehicle_status(0)
    assert st.mode == "OFFBOARD" and st.pos_ned_m[2] < -2.5
    return fleet, emu, c


def _time_until(emu, predicate, limit_s, step_s=0.01, client=None):
    t0 = emu.time_s
    while emu.time_s - t0 < limit_s:
        emu.advance(step_s)
        if client is not None:
            client.drain()
        if predicate(emu.vehicle_status(0)):
            return emu.time_s
    raise AssertionError("condition not reached")


def test_offboard_loss_failsafe_default_returns(emulated_vehicles, client_factory):
    _fleet, emu, c = _fly_offboard(emulated_vehicles, client_factory)
    t_last = emu.vehicle_status(0).last_setpoint_t_s
    t_fail = _time_until(emu, lambda s: s.mode != "OFFBOARD", 5.0, client=c)
    assert t_fail - t_last == pytest.approx(1.0, abs=0.025)  # COM_OF_LOSS_T
    st = emu.vehicle_status(0)
    assert st.mode == "AUTO.RTL" and st.failsafe  # COM_OBL_RC_ACT 0 without RC -> Return
    emu.advance(1.1)
    hb = c.heartbeat(cond=lambda m: m.custom_mode == modes.PX4_RTL.custom_mode)
    assert hb.system_status == 5  # CRITICAL while in failsafe


def test_offboard_loss_action_and_timeout_are_parameters(emulated_vehicles, client_factory):
    _fleet, emu, _c = _fly_offboard(
        emulated_vehicles, client_factory, COM_OBL_RC_ACT=5, COM_OF_LOSS_T=2.5
    )
    t_last = emu.vehicle_status(0).last_setpoint_t_s
    t_fail = _time_until(emu, lambda s: s.mode != "OFFBOARD", 6.0)
    assert t_fail - t_last == pytest.approx(2.5, abs=0.025)
    st = emu.vehicle_status(0)
    assert st.mode == "AUTO.LOITER" and not st.landed
    z = st.pos_ned_m[2]
    emu.advance(3.0)
    assert emu.vehicle_status(0).pos_ned_m[2] == pytest.approx(z, abs=0.2)  # holds


def test_offboard_loss_param_set_over_mavlink(emulated_vehicles, client_factory):
    _fleet, emu, c = _fly_offboard(emulated_vehicles, client_factory)
    as_float = struct.unpack("<f", struct.pack("<i", 4))[0]  # PX4 INT32 bytewise
    c.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", as_float, 6)
    emu.advance(0.02)
    echo = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 4
    c.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 0.5, 9)
    emu.advance(0.02)
    _stream(c, emu, 0.5)
    t_last = emu.vehicle_status(0).last_setpoint_t_s
    t_fail = _time_until(emu, lambda s: s.mode != "OFFBOARD", 3.0)
    assert t_fail - t_last == pytest.approx(0.5, abs=0.025)
    assert emu.vehicle_status(0).mode == "AUTO.LAND"


def test_offboard_reaches_setpoint_and_echoes_target(emulated_vehicles, client_factory):
    _fleet, emu, c = _fly_offboard(emulated_vehicles, client_factory)
    _stream(c, emu, 12.0, x=6.0, y=-3.0, z=-4.0, yaw=math.pi / 2)
    st = emu.vehicle_status(0)
    assert math.dist(st.pos_ned_m, (6.0, -3.0, -4.0)) < 0.3
    assert st.yaw_rad == pytest.approx(math.pi / 2, abs=0.05)
    c.position_target(6.0, -3.0, -4.0, yaw=math.pi / 2)
    emu.advance(0.2)
    tgt = c.recv("POSITION_TARGET_LOCAL_NED", cond=lambda m: m.x == 6.0)
    # PX4 echoes the position controller's setpoint: position, velocity, acceleration all set
    assert (tgt.y, tgt.z, tgt.type_mask, tgt.coordinate_frame) == (-3.0, -4.0, 0, 1)


def test_body_ned_velocity_is_rotated_by_heading(emulated_vehicles, client_factory):
    _fleet, emu, c = _fly_offboard(emulated_vehicles, client_factory)
    _stream(c, emu, 5.0, z=-3.0, yaw=math.pi / 2)  # face east
    p0 = emu.vehicle_status(0).pos_ned_m
    # 1 m/s "forward" in BODY_NED = east
    _stream(c, emu, 4.0, type_mask=VEL_YAW, frame=8, vx=1.0, yaw=math.pi / 2)
    p1 = emu.vehicle_status(0).pos_ned_m
    assert p1[1] - p0[1] > 2.0 and abs(p1[0] - p0[0]) < 0.5


def test_global_int_setpoint_converted_about_home(emulated_vehicles, client_factory):
    _fleet, emu, c = _fly_offboard(emulated_vehicles, client_factory)
    lat = 47.397742 + math.degrees(5.0 / 6371000.0)  # 5 m north of home
    for _ in range(200):
        c.mav.set_position_target_global_int_send(
            0, 1, 1, 6, POS_YAW, round(lat * 1e7), round(8.545594e7), 4.0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        emu.advance(0.05)
        c.drain()
    st = emu.vehicle_status(0)
    assert math.dist(st.pos_ned_m, (5.0, 0.0, -4.0)) < 0.3


def test_unsupported_setpoints_are_ignored(emulated_vehicles, client_factory):
    _fleet, emu, c = _fly_offboard(emulated_vehicles, client_factory)
    before = emu.vehicle_status(0).counters["setpoints_rejected"]
    c.position_target(50.0, 0.0, -3.0, frame=7)  # LOCAL_OFFSET_NED: not a PX4 frame
    c.position_target(50.0, 0.0, -3.0, type_mask=0x0FFB)  # x only: per-axis not emulated
    c.position_target(math.nan, 0.0, -3.0)  # non-finite position
    emu.advance(0.05)
    assert emu.vehicle_status(0).counters["setpoints_rejected"] == before + 3

"""The ArduPilot flavour, flown by a pymavlink script written for ArduPilot SITL (TCP 5760 style),
plus GUIDED rules: takeoff preconditions, GUID_TIMEOUT, frames, ack codes, C-cast parameters."""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

ACCEPTED, FAILED, UNSUPPORTED = 0, 4, 3
GUIDED, LAND, LOITER, AUTO, ACRO = 4, 9, 5, 3, 1


def _wait(master, mtype, cond, timeout=30.0):
    m = master.recv_match(type=mtype, blocking=True, timeout=timeout, condition=None)
    while m is not None and not cond(m):
        m = master.recv_match(type=mtype, blocking=True, timeout=timeout)
    assert m is not None, f"timed out waiting for {mtype}"
    return m


def _ack(master, command, timeout=5.0):
    return _wait(master, "COMMAND_ACK", lambda m: m.command == command, timeout).result


@pytest.mark.timeout(120)
def test_sitl_style_script_guided_takeoff_goto_land(emulated_vehicles):
    fleet = emulated_vehicles(n=2, speedup=20, autopilot="ardupilot")
    # --- the script, as written for `sim_vehicle.py -v ArduCopter` (tcp:127.0.0.1:5770 etc.) ---
    master = mavutil.mavlink_connection(fleet.connection_strings[1], source_system=255)
    master.wait_heartbeat(timeout=10)
    assert master.target_system == 2
    assert master.flightmode == "STABILIZE"
    master.mav.request_data_stream_send(
        master.target_system, master.target_component, mavutil.mavlink.MAV_DATA_STREAM_ALL, 10, 1
    )
    _wait(master, "SYS_STATUS", lambda m: m.onboard_control_sensors_health & 0x10000000)
    master.set_mode("GUIDED")
    assert _ack(master, mavutil.mavlink.MAV_CMD_DO_SET_MODE) == ACCEPTED
    master.arducopter_arm()
    assert _ack(master, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == ACCEPTED
    master.motors_armed_wait()
    master.mav.command_long_send(
        master.target_system,
        master.target_component,
        mavutil.mavlink.MAV_CMD_NAV_TAKEOFF,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        10,
    )
    assert _ack(master, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF) == ACCEPTED
    _wait(master, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 9000)
    master.mav.set_position_target_local_ned_send(
        0,
        master.target_system,
        master.target_component,
        mavutil.mavlink.MAV_FRAME_LOCAL_NED,
        0b110111111000,
        20,
        10,
        -10,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    pos = _wait(
        master,
        "LOCAL_POSITION_NED",
        lambda m: math.dist((m.x, m.y, m.z), (20, 10, -10)) < 1.0,
        60,
    )
    assert pos is not None
    master.set_mode("LAND")
    assert _ack(master, mavutil.mavlink.MAV_CMD_DO_SET_MODE) == ACCEPTED
    master.motors_disarmed_wait()
    # --- end of script ---
    st = fleet.status(1)
    assert st.mode == "LAND" and not st.armed and st.landed
    assert math.dist(st.pos_ned_m[:2], (20, 10)) < 1.0
    master.close()


def _guided_flying(emulated_vehicles, client_factory, **config):
    fleet = emulated_vehicles(n=1, speedup=20, autopilot="ardupilot", **config)
    c = client_factory(fleet.connection_strings[0])
    c.heartbeat()
    c.request_streams()  # Copter streams nothing but HEARTBEAT until asked
    c.wait_ready()
    return fleet, c


def test_ardupilot_ack_codes(emulated_vehicles, client_factory):
    _fleet, c = _guided_flying(emulated_vehicles, client_factory)
    hb = c.heartbeat()
    assert hb.autopilot == 3 and hb.custom_mode == 0  # STABILIZE
    assert c.command(22, 0, 0, 0, 0, 0, 0, 5) == FAILED  # takeoff needs GUIDED
    # disarmed, Copter switches to any mode (measured on SITL); arming there is refused
    assert c.command(176, 1, AUTO) == ACCEPTED
    assert c.command(400, 1) == FAILED  # AUTO is not armable (no mission)
    assert c.command(176, 1, ACRO) == ACCEPTED
    assert c.command(400, 1) == FAILED  # ACRO needs sticks: not emulated
    assert c.command(176, 1, 99) == FAILED  # no such mode
    assert c.command(176, 1, LAND) == ACCEPTED
    assert c.command(400, 1) == FAILED  # LAND is not armable
    assert c.command(176, 1, GUIDED) == ACCEPTED
    assert c.command(22, 0, 0, 0, 0, 0, 0, 5) == FAILED  # takeoff needs armed
    assert c.command(400, 1) == ACCEPTED
    assert c.command(22, 0, 0, 0, 0, 0, 0, 0) == FAILED  # altitude must be above us
    assert c.command(22, 0, 0, 0, 0, 0, 0, 5) == ACCEPTED
    c.recv("GLOBAL_POSITION_INT", 20, lambda m: m.relative_alt > 4000)
    assert c.command(22, 0, 0, 0, 0, 0, 0, 5) == FAILED  # already flying
    assert c.command(176, 1, ACRO) == FAILED  # armed: only modes the emulator can fly
    assert c.command(400, 0) == FAILED  # disarm in the air
    assert c.command(400, 0, 21196) == ACCEPTED
    assert c.command(31000) == UNSUPPORTED
    c.mav.set_mode_send(1, 1, LOITER)  # SET_MODE is acked with command 11
    assert c.recv("COMMAND_ACK", cond=lambda m: m.command == 11).result == ACCEPTED


def test_guided_velocity_times_out_position_persists(emulated_vehicles, client_factory):
    _fleet, c = _guided_flying(emulated_vehicles, client_factory, params={"GUID_TIMEOUT": 1.0})
    assert c.command(176, 1, GUIDED) == ACCEPTED
    assert c.command(400, 1) == ACCEPTED
    assert c.command(22, 0, 0, 0, 0, 0, 0, 5) == ACCEPTED
    c.recv("GLOBAL_POSITION_INT", 20, lambda m: m.relative_alt > 4500)
    # one velocity target (BODY_OFFSET_NED, heading north): moves, then stops after GUID_TIMEOUT
    c.position_target(0, 0, 0, type_mask=0x0DC7, frame=9, vx=2.0)
    moving = c.recv("LOCAL_POSITION_NED", 10, lambda m: m.vx > 1.5)
    stopped = c.recv("LOCAL_POSITION_NED", 20, lambda m: abs(m.vx) < 0.05 and m.x > 0.5)
    assert (stopped.time_boot_ms - moving.time_boot_ms) / 1000.0 < 6.0
    x_stop = stopped.x
    later = c.recv("LOCAL_POSITION_NED", 10, lambda m: m.time_boot_ms > stopped.time_boot_ms + 3000)
    assert later.x == pytest.approx(x_stop, abs=0.3)  # stays stopped
    # one position target (LOCAL_OFFSET_NED): persists until reached
    c.position_target(-6.0, 4.0, 0.0, type_mask=0x0DF8, frame=7)
    c.recv(
        "LOCAL_POSITION_NED",
        30,
        lambda m: math.dist((m.x, m.y), (x_stop - 6.0, 4.0)) < 0.3 and abs(m.vx) < 0.1,
    )


def test_setpoints_ignored_outside_guided(emulated_vehicles, client_factory):
    fleet, c = _guided_flying(emulated_vehicles, client_factory)
    c.position_target(5.0, 5.0, -5.0)
    c.heartbeat()
    assert fleet.status(0).counters["setpoints_ignored"] >= 1
    assert fleet.status(0).pos_ned_m == (0.0, 0.0, 0.0)


def test_ardupilot_params_are_cast(emulated_vehicles, client_factory):
    _fleet, c = _guided_flying(emulated_vehicles, client_factory)
    c.mav.param_request_read_send(1, 1, b"DISARM_DELAY", -1)
    p = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "DISARM_DELAY")
    assert p.param_value == 10.0 and p.param_type == 2  # INT8, value cast to float
    c.mav.param_set_send(1, 1, b"DISARM_DELAY", 3.0, 2)
    p = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "DISARM_DELAY")
    assert p.param_value == 3.0
    c.mav.param_request_read_send(1, 1, b"MAV_SYSID", -1)
    assert c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MAV_SYSID").param_value == 1
    # DISARM_DELAY now 3 s: armed on the ground in GUIDED without takeoff
    assert c.command(176, 1, GUIDED) == ACCEPTED
    assert c.command(400, 1) == ACCEPTED
    t_arm = c.recv("SYSTEM_TIME").time_boot_ms
    c.heartbeat(20, lambda m: not m.base_mode & 128)
    t_off = c.recv("SYSTEM_TIME").time_boot_ms
    assert 2.5 <= (t_off - t_arm) / 1000.0 <= 4.5

"""pymavlink transcripts against the PX4 flavour: every command and every ack code it gives."""

from __future__ import annotations

import itertools
import math

from fcdapf_mav.emulator import modes

ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
ARM, TAKEOFF, LAND, RTL, LOITER_UNLIM, SET_MODE = 400, 22, 21, 20, 17, 176
HOLD = modes.PX4_LOITER.custom_mode


def test_heartbeat_identity_and_rate(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20)
    c = client_factory(fleet.connection_strings[0])
    first = c.heartbeat()
    assert (first.type, first.autopilot, first.mavlink_version) == (2, 12, 3)
    assert first.base_mode & 1 and not first.base_mode & 128
    assert first.custom_mode == HOLD
    assert first.system_status == 3
    # 1 Hz in vehicle time: consecutive heartbeats are 1 s of SYSTEM_TIME apart.
    times = []
    for _ in range(3):
        c.heartbeat()
        times.append(c.recv("SYSTEM_TIME").time_boot_ms)
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert all(900 <= g <= 1100 for g in gaps), gaps


def test_arm_refused_before_boot_then_force(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20, boot_time_s=600.0)
    c = client_factory(fleet.connection_strings[0])
    c.heartbeat()
    health = c.recv("SYS_STATUS").onboard_control_sensors_health
    assert not health & 0x10000000  # not armable yet
    assert c.command(ARM, 1) == TEMP_REJECTED
    assert c.command(ARM, 1, 21196) == ACCEPTED  # force skips the pre-arm checks
    assert c.heartbeat(cond=lambda m: m.base_mode & 128).system_status == 4


def test_arm_disarm_in_air_rules(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20)
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    assert c.command(ARM, 1) == ACCEPTED
    assert c.command(ARM, 1) == ACCEPTED  # already armed
    assert c.command(TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == ACCEPTED
    c.recv("LOCAL_POSITION_NED", 20, lambda m: m.z < -2.0)
    assert c.command(ARM, 0) == TEMP_REJECTED  # in the air
    assert c.command(ARM, 0, 21196) == ACCEPTED  # forced
    c.heartbeat(cond=lambda m: not m.base_mode & 128)


def test_takeoff_hold_land_autodisarm(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20)
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    assert c.command(ARM, 1) == ACCEPTED
    assert c.command(TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == ACCEPTED
    c.heartbeat(cond=lambda m: m.custom_mode == modes.PX4_TAKEOFF.custom_mode)
    c.recv("EXTENDED_SYS_STATE", 5, lambda m: m.landed_state == 3)
    # AUTO.TAKEOFF -> Hold near MIS_TAKEOFF_ALT (2.5 m)
    c.heartbeat(20, lambda m: m.custom_mode == HOLD)
    pos = c.recv("LOCAL_POSITION_NED", 20, lambda m: abs(m.z + 2.5) < 0.15 and abs(m.vz) < 0.1)
    assert abs(pos.x) < 0.2 and abs(pos.y) < 0.2
    assert c.recv("EXTENDED_SYS_STATE").landed_state == 2
    assert c.command(LAND) == ACCEPTED
    c.heartbeat(cond=lambda m: m.custom_mode == modes.PX4_LAND.custom_mode)
    c.recv("EXTENDED_SYS_STATE", 5, lambda m: m.landed_state == 4)
    touchdown = c.recv("EXTENDED_SYS_STATE", 30, lambda m: m.landed_state == 1)
    t_land = c.recv("SYSTEM_TIME").time_boot_ms
    c.heartbeat(30, lambda m: not m.base_mode & 128)
    t_disarm = c.recv("SYSTEM_TIME").time_boot_ms
    assert touchdown is not None
    assert 1.0 <= (t_disarm - t_land) / 1000.0 <= 3.5  # COM_DISARM_LAND = 2 s


def test_preflight_autodisarm(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20, params={"COM_DISARM_PRFLT": 3.0})
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    assert c.command(ARM, 1) == ACCEPTED
    t_arm = c.recv("SYSTEM_TIME").time_boot_ms
    c.heartbeat(20, lambda m: not m.base_mode & 128)
    t_off = c.recv("SYSTEM_TIME").time_boot_ms
    assert 2.5 <= (t_off - t_arm) / 1000.0 <= 4.5


def test_mode_changes_and_refusals(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20)
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    # disarmed, PX4 switches to any known mode, even one it cannot fly; arming there is refused
    for main, sub in ((3, 0), (1, 0), (4, 4), (6, 0)):  # POSCTL, MANUAL (no RC), MISSION, OFFBOARD
        assert c.set_mode_px4(main, sub) == ACCEPTED
        want = modes.px4_custom_mode(main, sub)
        c.heartbeat(cond=lambda m, want=want: m.custom_mode == want)
        assert c.command(ARM, 1) == TEMP_REJECTED
    assert c.set_mode_px4(42) == TEMP_REJECTED  # no such mode
    assert c.set_mode_px4(4, 6) == ACCEPTED  # AUTO.LAND
    c.heartbeat(cond=lambda m: m.custom_mode == modes.PX4_LAND.custom_mode)
    assert c.command(ARM, 1) == TEMP_REJECTED  # not armable in Land
    assert c.command(LOITER_UNLIM) == ACCEPTED
    c.heartbeat(cond=lambda m: m.custom_mode == HOLD)
    assert c.command(RTL) == ACCEPTED
    c.heartbeat(cond=lambda m: m.custom_mode == modes.PX4_RTL.custom_mode)
    # SET_MODE message: acked as DO_SET_MODE
    c.mav.set_mode_send(1, 1, HOLD)
    ack = c.recv("COMMAND_ACK", cond=lambda m: m.command == SET_MODE)
    assert ack.result == ACCEPTED
    c.heartbeat(cond=lambda m: m.custom_mode == HOLD)


def test_rtl_returns_home_and_lands(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=25, params={"RTL_RETURN_ALT": 5.0})
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    for _ in range(5):  # a short setpoint stream, then OFFBOARD to fly away
        c.position_target(8.0, 4.0, -4.0)
    assert c.command(ARM, 1) == ACCEPTED
    assert c.set_mode_px4(6) == ACCEPTED
    for _ in range(400):
        c.position_target(8.0, 4.0, -4.0)
        p = c.local_position()
        if math.dist((p.x, p.y, p.z), (8.0, 4.0, -4.0)) < 0.5:
            break
    assert math.dist((p.x, p.y, p.z), (8.0, 4.0, -4.0)) < 0.5
    assert c.command(RTL) == ACCEPTED
    c.heartbeat(60, lambda m: not m.base_mode & 128)
    p = c.local_position()
    assert math.hypot(p.x, p.y) < 1.0 and abs(p.z) < 0.1


def test_unknown_command_unsupported_and_command_int(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20)
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    assert c.command(31000) == UNSUPPORTED
    assert c.command(179, 1) == UNSUPPORTED  # DO_SET_HOME is not emulated
    assert c.command_int(ARM, 0, 1) == 9  # PX4: COMMAND_INT only in frame GLOBAL_INT
    assert c.command_int(31000, 6) == 9
    assert c.command_int(ARM, 5, 1) == ACCEPTED
    assert c.command_int(ARM, 5, 0) == ACCEPTED
    assert c.command_int(31000, 5) == UNSUPPORTED


def test_message_interval_and_requests(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=10)
    c = client_factory(fleet.connection_strings[0])
    c.heartbeat()
    # LOCAL_POSITION_NED (32) at 2 Hz instead of 30
    assert c.command(511, 32, 500_000) == ACCEPTED
    c.local_position()
    stamps = [c.local_position().time_boot_ms for _ in range(4)]
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    assert all(480 <= g <= 520 for g in gaps), gaps
    result, interval = c.command_with(510, "MESSAGE_INTERVAL", 32)
    assert result == ACCEPTED and interval.interval_us == 500_000
    assert c.command(511, 32, -1) == ACCEPTED  # stop
    assert c.command(511, 0, 1_000_000) == FAILED  # HEARTBEAT cannot be changed
    assert c.command(511, 60000, 1_000_000) == FAILED  # not a stream
    result, av = c.command_with(512, "AUTOPILOT_VERSION", 148)  # REQUEST_MESSAGE
    assert result == ACCEPTED
    caps = av.capabilities
    assert caps & 8192 and caps & 8 and caps & 128 and caps & 256 and caps & 16  # v2, INT, ...
    assert not caps & 4 and not caps & 32 and not caps & 64  # no MISSION_INT, FTP, attitude
    assert c.command_with(520, "AUTOPILOT_VERSION", 1)[0] == ACCEPTED
    result, home = c.command_with(512, "HOME_POSITION", 242)
    assert result == ACCEPTED
    assert home.latitude == round(47.397742e7) and home.altitude == 488000
    assert c.command(512, 60000) == DENIED


def test_target_filtering(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=2, speedup=20)
    c = client_factory(fleet.connection_strings[0], target=1)
    c.heartbeat()
    # addressed to system 2: vehicle 1 must stay silent
    c.mav.command_long_send(2, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0)
    c.mav.command_long_send(1, 100, 31000, 0, 0, 0, 0, 0, 0, 0, 0)  # another component
    # broadcast target 0: answered
    c.mav.command_long_send(0, 0, 31001, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = c.recv("COMMAND_ACK")
    assert ack.command == 31001 and ack.result == UNSUPPORTED
    assert ack.target_system == 255
    st = fleet.emulator.stats()
    assert st.vehicles[0]["counters"]["rx_not_for_us"] >= 2


def test_timesync_and_ping(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=10)
    c = client_factory(fleet.connection_strings[0])
    c.heartbeat()
    c.mav.timesync_send(0, 123456789)
    ts = c.recv("TIMESYNC", cond=lambda m: m.ts1 == 123456789)
    boot_ms = c.recv("SYSTEM_TIME").time_boot_ms
    assert 0 < ts.tc1 <= boot_ms * 1e6 + 1e9  # vehicle time in ns
    c.mav.ping_send(42, 7, 0, 0)
    pong = c.recv("PING", cond=lambda m: m.seq == 7)
    assert pong.time_usec == 42 and pong.target_system == 255


def test_telemetry_content(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=2, speedup=10)
    c2 = client_factory(fleet.connection_strings[1], target=2)
    c2.heartbeat()
    c2.wait_ready()
    gp = c2.recv("GLOBAL_POSITION_INT")
    home = c2.recv("HOME_POSITION", 30)
    assert (gp.lat, gp.lon) == (home.latitude, home.longitude)
    assert gp.relative_alt == 0 and gp.alt == 488000
    # vehicle 2 starts spacing_m = 2 m east of vehicle 1's home
    east_m = (
        (home.longitude * 1e-7 - 8.545594)
        * math.pi
        / 180
        * 6371000
        * math.cos(math.radians(47.397742))
    )
    assert abs(east_m - 2.0) < 0.01
    q = c2.recv("ATTITUDE_QUATERNION")
    assert abs(q.q1 - 1.0) < 1e-6
    bat = c2.recv("BATTERY_STATUS", 10)
    assert bat.battery_remaining == 100 and bat.voltages[0] == 16800
    gps = c2.recv("GPS_RAW_INT")
    assert gps.fix_type == 3 and gps.satellites_visible >= 10
    for name in ("VFR_HUD", "ALTITUDE", "EXTENDED_SYS_STATE", "ATTITUDE"):
        c2.recv(name, 10)
    sys_status = c2.recv("SYS_STATUS")
    assert sys_status.onboard_control_sensors_present & 0x20
    assert sys_status.onboard_control_sensors_health & 0x10000020 == 0x10000020

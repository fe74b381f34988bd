"""Conformance sequences for PX4: one scripted client session, run unchanged against real PX4
SITL (SIH, ``start_px4.sh --speed-factor``) and the emulator's PX4 flavour. Each sequence writes
what it saw into the observation record.

Order matters (one boot): streams, heartbeat, message intervals, parameters, commands, arming
refusals, pre-flight auto-disarm, takeoff, offboard entry, setpoints, offboard loss, land.
A second boot without GPS runs ``run_not_ready``.
"""

from __future__ import annotations

import math

from .mavclient import VehicleClient, angle_diff
from .observe import Observations, dedup, float_of_bytewise, param_record
from .steps import (
    SP_HZ,
    Step,
    disarm_in_air_then_land,
    echo_mask,
    logged,
    mean_velocity,
    mode_of,
    near,
    request_autopilot_version,
    run_steps,
    settle,
    settle_still,
    window,
)

OFFBOARD = 393216
TAKEOFF = 33816576
HOLD_MASK = 0x09F8
READ_PARAMS = (
    "MIS_TAKEOFF_ALT",
    "RTL_RETURN_ALT",
    "COM_OF_LOSS_T",
    "COM_OBL_RC_ACT",
    "COM_DISARM_LAND",
    "COM_DISARM_PRFLT",
    "NAV_DLL_ACT",
    "MAV_SYS_ID",
    "NAV_ACC_RAD",
    "MPC_XY_VEL_MAX",
    "MPC_LAND_SPEED",
)
STREAM_WINDOW_S = 10.0
TRIMMED_HZ = {
    30: 10.0,  # ATTITUDE
    32: 10.0,  # LOCAL_POSITION_NED
    33: 10.0,  # GLOBAL_POSITION_INT
    31: 0.0,  # ATTITUDE_QUATERNION
    105: 0.0,  # HIGHRES_IMU
    331: 0.0,  # ODOMETRY
    141: 0.0,  # ALTITUDE
    36: 0.0,  # SERVO_OUTPUT_RAW
    132: 0.0,  # DISTANCE_SENSOR
    83: 0.0,  # ATTITUDE_TARGET
    111: 0.0,  # TIMESYNC
    74: 0.0,  # VFR_HUD
}
"""After the default streams are observed, the client slows PX4's onboard set (about 250
messages per vehicle second, 2500 per wall second at 10x) to what it reads, as ground stations
do; the acks are not compared (the emulator lacks some of these streams)."""


def seq_default_streams(c: VehicleClient, obs: Observations) -> None:
    """What is streamed before a client asks for anything (rates in vehicle Hz)."""
    for name, rate in window(c, STREAM_WINDOW_S).items():
        obs.put(f"streams.default.{name}", rate)


def trim_streams(c: VehicleClient) -> None:
    for msgid, hz in TRIMMED_HZ.items():
        c.command(511, msgid, 1e6 / hz if hz > 0 else -1)


def seq_heartbeat(c: VehicleClient, obs: Observations) -> None:
    """What discovery sees once the vehicle has booted (the first ones may still say UNINIT)."""
    hb = c.heartbeat()
    for k in ("type", "autopilot", "base_mode", "custom_mode", "system_status", "mavlink_version"):
        obs.put(f"heartbeat.{k}", getattr(hb, k))


def _rate(c: VehicleClient, name: str, window_s: float = 5.0) -> float:
    return window(c, window_s).get(name, 0.0)


def seq_message_interval(c: VehicleClient, obs: Observations) -> None:
    """SET/GET_MESSAGE_INTERVAL, REQUEST_MESSAGE and REQUEST_DATA_STREAM."""
    trim_streams(c)
    bat = 147
    obs.put("interval.set_10hz.ack", c.command(511, bat, 100_000))
    obs.put("interval.set_10hz.rate", _rate(c, "BATTERY_STATUS"))
    obs.put("interval.stop.ack", c.command(511, bat, -1))
    obs.put("interval.stop.rate", _rate(c, "BATTERY_STATUS"))
    obs.put("interval.default.ack", c.command(511, bat, 0))
    obs.put("interval.default.rate", _rate(c, "BATTERY_STATUS", 10.0))
    c.mav.command_long_send(c.sysid, 1, 510, 0, bat, 0, 0, 0, 0, 0, 0)
    reply = c.recv("MESSAGE_INTERVAL", 3.0, lambda m: m.message_id == bat, fail=False)
    obs.put("interval.get.interval_us", None if reply is None else reply.interval_us)
    obs.put("interval.heartbeat.ack", c.command(511, 0, 1_000_000))
    obs.put("interval.not_streamable.ack", c.command(511, 73, 100_000))  # MISSION_ITEM_INT
    request_autopilot_version(c, obs)
    before = _rate(c, "GLOBAL_POSITION_INT", 3.0)
    c.mav.request_data_stream_send(c.sysid, 1, 6, 1, 1)  # POSITION group at 1 Hz
    after = _rate(c, "GLOBAL_POSITION_INT", 5.0)
    obs.put("request_data_stream.position_1hz.changed", after != before)
    c.command(511, 33, 100_000)  # GLOBAL_POSITION_INT back to 10 Hz, whatever happened


def seq_params(c: VehicleClient, obs: Observations) -> None:
    """PARAM_REQUEST_READ of the parameters clients use; PARAM_SET echoes (INT32 bytewise)."""
    for name in READ_PARAMS:
        obs.put(f"params.read.{name}", param_record(c.param_read(name), bytewise=True))
    obs.put("params.read.unknown", param_record(c.param_read("NO_SUCH_PARAM"), bytewise=True))
    obs.put(
        "params.set.MIS_TAKEOFF_ALT", param_record(c.param_set("MIS_TAKEOFF_ALT", 4.0, 9), True)
    )
    obs.put(
        "params.set.NAV_DLL_ACT",
        param_record(c.param_set("NAV_DLL_ACT", float_of_bytewise(0), 6), bytewise=True),
    )
    obs.put(
        "params.set.type_mismatch",
        param_record(c.param_set("COM_OBL_RC_ACT", 4.0, 9, vehicle_s=2.0), bytewise=True),
    )
    obs.put(
        "params.after_type_mismatch.COM_OBL_RC_ACT",
        param_record(c.param_read("COM_OBL_RC_ACT"), bytewise=True),
    )
    obs.put(
        "params.set.out_of_range",
        param_record(c.param_set("MPC_XY_VEL_MAX", 1000.0, 9), bytewise=True),
    )
    c.param_set("MPC_XY_VEL_MAX", 12.0, 9)


def seq_commands(c: VehicleClient, obs: Observations) -> None:
    """Unknown commands, COMMAND_INT frames, and the modes a vehicle without RC or mission
    cannot fly, asked for while disarmed."""
    obs.put("commands.unknown_long.ack", c.command(31010))
    # one command id per frame, so that a late ack cannot pass for the next one's
    known = {
        0: (176, (1, 4, 3)),  # DO_SET_MODE Hold
        2: (511, (147, 0)),  # SET_MESSAGE_INTERVAL BATTERY_STATUS default
        5: (400, (0,)),  # disarm (already disarmed)
        6: (520, (1,)),  # REQUEST_AUTOPILOT_CAPABILITIES
    }
    for frame, (command, params) in known.items():
        obs.put(f"commands.unknown_int_frame{frame}.ack", c.command_int(31011 + frame, frame))
        obs.put(f"commands.known_int_frame{frame}.ack", c.command_int(command, frame, *params))
    obs.put("commands.disarm_when_disarmed.ack", c.command(400, 0))
    for name, main, sub in (
        ("POSCTL", 3, 0),
        ("MANUAL", 1, 0),
        ("OFFBOARD", 6, 0),
        ("MISSION", 4, 4),
    ):
        obs.put(f"commands.mode_{name}_disarmed.ack", c.command(176, 1, main, sub))
        c.idle(1.0)
        obs.put(f"commands.mode_{name}_disarmed.mode", mode_of(c.heartbeat()))
        obs.put(f"commands.arm_in_{name}.ack", c.command(400, 1))
        c.command(400, 0)
        c.command(176, 1, 4, 3)


def seq_arm_refusals(c: VehicleClient, obs: Observations) -> None:
    """Arming in a mode that does not allow it."""
    obs.put("arm_refusal.set_land.ack", c.command(176, 1, 4, 6))
    obs.put("arm_refusal.in_land.ack", c.command(400, 1))
    obs.put("arm_refusal.in_land.armed", bool(c.heartbeat().base_mode & 128))
    obs.put("arm_refusal.back_to_hold.ack", c.command(176, 1, 4, 3))


def seq_preflight_disarm(c: VehicleClient, obs: Observations) -> None:
    """Armed without a takeoff, PX4 disarms by itself (COM_DISARM_PRFLT, 10 s)."""
    obs.put("preflight_disarm.arm.ack", c.command(400, 1))
    c.heartbeat(3.0, lambda m: m.base_mode & 128)
    armed_at = c.vt_s
    hb = c.heartbeat(25.0, lambda m: not m.base_mode & 128, fail=False)
    obs.put("preflight_disarm.disarmed", hb is not None)
    obs.put("preflight_disarm.after_5_to_15s", hb is not None and 5.0 < c.vt_s - armed_at < 15.0)


def home_amsl_m(c: VehicleClient) -> float:
    """Home altitude AMSL from GLOBAL_POSITION_INT (alt - relative_alt)."""
    m = c.recv("GLOBAL_POSITION_INT", 3.0)
    return (m.alt - m.relative_alt) / 1000.0


def seq_takeoff(c: VehicleClient, obs: Observations) -> None:
    """Arm, MAV_CMD_NAV_TAKEOFF to home + 5 m: modes and landed states on the way."""
    home = home_amsl_m(c)
    c.mark(keep_log=True)
    obs.put("takeoff.arm.ack", c.command(400, 1))
    c.idle(1.0)  # armed on the ground first (PX4 spools up before it climbs; so may others)
    obs.put("takeoff.ack", c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, home + 5.0))
    c.wait(
        lambda m: m.get_type() == "LOCAL_POSITION_NED" and abs(m.z + 5.0) < 0.5 and abs(m.vz) < 0.2,
        40.0,
        "climb to 5 m",
        fail=False,
    )
    c.heartbeat(5.0, lambda m: m.custom_mode != TAKEOFF, fail=False)
    hbs = logged(c, "HEARTBEAT")
    obs.put("takeoff.modes", dedup(mode_of(m) for m in hbs))
    obs.put("takeoff.landed_states", dedup(m.landed_state for m in logged(c, "EXTENDED_SYS_STATE")))
    obs.put("takeoff.reached_5m", abs(c.position()[2] + 5.0) < 0.6)
    obs.put("takeoff.system_status", hbs[-1].system_status if hbs else None)
    c.mark()


def seq_offboard_entry(c: VehicleClient, obs: Observations) -> tuple[float, float, float]:
    """Armed in the air: modes that need RC, OFFBOARD without and with a setpoint stream."""
    for name, main in (("POSCTL", 3), ("MANUAL", 1)):
        obs.put(f"offboard.armed_{name}.ack", c.command(176, 1, main, 0))
        c.idle(1.0)
        obs.put(f"offboard.armed_{name}.mode", mode_of(c.heartbeat()))
    obs.put("offboard.no_stream.ack", c.command(176, 1, 6, 0))
    c.idle(1.0)
    obs.put("offboard.no_stream.mode", mode_of(c.heartbeat()))
    hold = c.position()
    send = lambda: c.position_target(HOLD_MASK, pos=hold)  # noqa: E731
    c.idle(1.5, every=(1.0 / SP_HZ, send))
    obs.put("offboard.with_stream.ack", c.command(176, 1, 6, 0, every=(1.0 / SP_HZ, send)))
    hb = c.heartbeat(
        3.0, lambda m: m.custom_mode == OFFBOARD, every=(1.0 / SP_HZ, send), fail=False
    )
    obs.put("offboard.with_stream.mode", mode_of(hb))
    return hold


def seq_setpoints(c: VehicleClient, obs: Observations, hold: tuple[float, float, float]) -> None:
    """Type masks clients send, in OFFBOARD: position only (with and without FORCE), MAVSDK's
    0x09F8 with yaw, velocity, position + velocity, yaw rate, BODY_NED velocity, acceleration
    without and with FORCE (refused)."""
    n0, e0, d0 = hold
    every = 1.0 / SP_HZ

    def position_case(name: str, mask: int, target: tuple, yaw: float = 0.0) -> None:
        c.mark(keep_log=True)
        got = c.wait(
            lambda m: near(c, target),
            20.0,
            name,
            every=(every, lambda: c.position_target(mask, pos=target, yaw=yaw)),
            fail=False,
        )
        obs.put(f"setpoints.{name}.reached", got is not None)
        obs.put(f"setpoints.{name}.yaw_reached", abs(angle_diff(c.yaw(), yaw)) < 0.15)
        obs.put(f"setpoints.{name}.echo_type_mask", echo_mask(c))
        obs.put(f"setpoints.{name}.mode", mode_of(c.heartbeat()))

    def velocity_case(name: str, mask: int, frame: int, vel: tuple) -> None:
        """Stream ``vel`` for 3 s from a standstill: the vehicle ends up moving at it
        (BODY_NED: along the heading it had)."""
        settle(c, HOLD_MASK)
        heading = c.yaw()
        c.mark(keep_log=True)
        c.idle(3.0, every=(every, lambda: c.position_target(mask, frame, vel=vel)))
        vx, vy = mean_velocity(c, 1.0)
        want = math.atan2(vel[1], vel[0]) + (heading if frame == 8 else 0.0)
        obs.put(
            f"setpoints.{name}.moving_as_asked",
            # PX4 SIH converges slowly: 0.75-0.9 m/s after 3 s of 1 m/s (measured)
            0.5 < math.hypot(vx, vy) / math.hypot(vel[0], vel[1]) < 1.5
            and abs(angle_diff(math.atan2(vy, vx), want)) < 0.35,
        )
        obs.put(f"setpoints.{name}.echo_type_mask", echo_mask(c))
        obs.put(f"setpoints.{name}.mode", mode_of(c.heartbeat()))

    position_case("pos_0FF8", 0x0FF8, (n0 + 3.0, e0, d0), yaw=math.pi / 2)  # yaw ignored
    position_case("pos_0DF8", 0x0DF8, (n0 + 3.0, e0 + 3.0, d0), yaw=math.pi / 2)  # idem
    position_case("mavsdk_09F8", 0x09F8, (n0, e0, d0), yaw=math.pi / 2)
    velocity_case("vel_09C7", 0x09C7, 1, (1.0, 0.0, 0.0))
    velocity_case("body_ned_vel_0DC7", 0x0DC7, 8, (1.0, 0.0, 0.0))

    here = settle(c, HOLD_MASK)
    tgt = (here[0], here[1] - 3.0, d0)
    got = c.wait(
        lambda m: near(c, tgt, 0.6),
        20.0,
        "pos+vel",
        fail=False,
        every=(every, lambda: c.position_target(0x09C0, pos=tgt, vel=(0, -0.5, 0))),
    )
    obs.put("setpoints.pos_vel_09C0.reached", got is not None)

    here = settle(c, HOLD_MASK)
    yaw0 = c.yaw()
    c.idle(3.0, every=(every, lambda: c.position_target(0x05F8, pos=here, yaw_rate=0.5)))
    obs.put("setpoints.yaw_rate_05F8.turned_positive", 0.5 < angle_diff(c.yaw(), yaw0) < 2.5)

    # 3 s of 1 m/s^2 from a standstill: real PX4 SIH moves 0.06 / 0.64 / 1.54 m after 1 / 2 / 3 s
    # (measured), the emulator 0.37 / 1.73 / 4.09 m; after 2 s PX4 was too close to the 0.5 m
    for name, mask in (("acc_0C3F", 0x0C3F), ("force_acc_0E3F", 0x0E3F)):
        here = settle_still(c, HOLD_MASK)
        c.mark(keep_log=True)
        c.idle(3.0, every=(every, lambda mask=mask: c.position_target(mask, acc=(1.0, 0, 0))))
        obs.put(f"setpoints.{name}.moved_north", c.position()[0] - here[0] > 0.5)
        obs.put(f"setpoints.{name}.echo_type_mask", echo_mask(c))
        obs.put(f"setpoints.{name}.mode", mode_of(c.heartbeat()))


def seq_offboard_loss(c: VehicleClient, obs: Observations) -> None:
    """Stop streaming in OFFBOARD: the failsafe mode after COM_OF_LOSS_T (waited up to 60 s)."""
    settle(c, HOLD_MASK)
    mode_now = mode_of(c.heartbeat())
    hb = c.heartbeat(60.0, lambda m: mode_of(m) != mode_now, fail=False)
    obs.put("offboard_loss.mode_before", mode_now)
    obs.put("offboard_loss.mode_after", mode_of(hb))
    obs.put("offboard_loss.system_status", None if hb is None else hb.system_status)


def seq_land(c: VehicleClient, obs: Observations) -> None:
    """Back to Hold, disarm refused in the air, MAV_CMD_NAV_LAND, auto-disarm after landing."""
    obs.put("land.hold.ack", c.command(176, 1, 4, 3))
    disarm_in_air_then_land(c, obs, (0, 0, 0, math.nan, math.nan, math.nan, math.nan))


def run_all(c: VehicleClient) -> Observations:
    """Every PX4 sequence, in order, on one booted vehicle."""
    obs = Observations("px4")
    c.recv("ATTITUDE", 10.0)  # vehicle time known before any window starts
    state: dict[str, tuple[float, float, float]] = {}
    steps: list[Step] = [
        seq_default_streams,
        seq_heartbeat,
        seq_message_interval,
        seq_params,
        seq_commands,
        seq_arm_refusals,
        seq_preflight_disarm,
        seq_takeoff,
        ("offboard_entry", lambda: state.update(hold=seq_offboard_entry(c, obs))),
        ("setpoints", lambda: seq_setpoints(c, obs, state["hold"])),
        seq_offboard_loss,
        seq_land,
    ]
    return run_steps(c, obs, steps)


def run_not_ready(c: VehicleClient) -> Observations:
    """A vehicle whose position estimate never becomes valid (PX4 without GPS)."""
    obs = Observations("px4")
    obs.begin("not_ready")
    c.recv("ATTITUDE", 10.0)
    trim_streams(c)
    c.idle(3.0)
    st = c.recv("SYS_STATUS", 3.0)
    obs.put("not_ready.prearm_healthy", bool(st.onboard_control_sensors_health & 0x10000000))
    obs.put("not_ready.arm.ack", c.command(400, 1))
    obs.put("not_ready.armed", bool(c.heartbeat().base_mode & 128))
    obs.put("not_ready.takeoff.ack", c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, math.nan))
    obs.put("not_ready.mode_after_takeoff", mode_of(c.heartbeat()))
    obs.put("not_ready.set_hold.ack", c.command(176, 1, 4, 3))
    obs.put("not_ready.set_offboard.ack", c.command(176, 1, 6, 0))
    obs.begin(None)
    return obs

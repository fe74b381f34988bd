"""Conformance sequences for ArduPilot Copter: one scripted client session on SERIAL0 (UDP to
14550 + 10 i, as raw SITL sends it), run unchanged against real ArduPilot SITL and the
emulator's ArduPilot flavour. Each sequence writes what it saw into the record.

Order matters (one boot): arming before the EKF is ready, heartbeat, what is streamed before
and after asking, message intervals, parameters, commands, GUIDED arm and takeoff, setpoints in
the four local frames, velocity timeout, land and auto-disarm, auto-disarm on the ground.
"""

from __future__ import annotations

import math

from .mavclient import VehicleClient, angle_diff
from .observe import Observations, dedup, param_record
from .steps import (
    SP_HZ,
    disarm_in_air_then_land,
    echo_mask,
    logged,
    mode_of,
    near,
    request_autopilot_version,
    run_steps,
    settle,
    window,
)

GUIDED, LAND, LOITER, STABILIZE = 4, 9, 5, 0
HOLD_MASK = 0x0DF8
FLIGHT_STREAMS = {
    "ATTITUDE": 10.0,
    "LOCAL_POSITION_NED": 10.0,
    "GLOBAL_POSITION_INT": 10.0,
    "EXTENDED_SYS_STATE": 2.0,
    "SYS_STATUS": 2.0,
    "POSITION_TARGET_LOCAL_NED": 4.0,
    "EKF_STATUS_REPORT": 2.0,
}
"""What the flying sequences ask for (Hz), by SET_MESSAGE_INTERVAL."""
MSG_IDS = {
    "ATTITUDE": 30,
    "LOCAL_POSITION_NED": 32,
    "GLOBAL_POSITION_INT": 33,
    "EXTENDED_SYS_STATE": 245,
    "SYS_STATUS": 1,
    "POSITION_TARGET_LOCAL_NED": 85,
    "EKF_STATUS_REPORT": 193,
    "BATTERY_STATUS": 147,
    "SYSTEM_TIME": 2,
}
READ_PARAMS = (
    "GUID_TIMEOUT",
    "DISARM_DELAY",
    "FS_GCS_ENABLE",
    "FS_GCS_TIMEOUT",
    "MAV_GCS_SYSID",
    "MAV_SYSID",
    "SYSID_THISMAV",
    "BATT_CAPACITY",
    "RTL_ALT",
    "WPNAV_SPEED",
)


def seq_arm_not_ready(c: VehicleClient, obs: Observations) -> None:
    """Right after boot the EKF has no position yet: arming and takeoff are refused (and
    Copter says why in a STATUSTEXT)."""
    hb = c.heartbeat()
    c.mark(keep_log=True)
    obs.put("not_ready.arm.ack", c.command(400, 1))
    obs.put("not_ready.armed", bool(c.heartbeat().base_mode & 128))
    obs.put("not_ready.statustext", bool(logged(c, "STATUSTEXT")))
    obs.put("not_ready.takeoff.ack", c.command(22, 0, 0, 0, 0, 0, 0, 5.0))
    obs.put("not_ready.mode", mode_of(hb))


def seq_streams(c: VehicleClient, obs: Observations) -> None:
    """Nothing but HEARTBEAT before asking (and now and then a TIMESYNC); REQUEST_DATA_STREAM
    ALL, then its stop."""
    for name, rate in window(c, 8.0, heartbeats=True).items():
        obs.put(f"streams.unasked.{name}", rate)
    obs.put("streams.unasked.timesync_within_15s", c.recv("TIMESYNC", 15.0, fail=False) is not None)
    c.mav.request_data_stream_send(c.sysid, 1, 0, 4, 1)  # MAV_DATA_STREAM_ALL at 4 Hz
    c.idle(2.0)
    for name, rate in window(c, 5.0).items():
        obs.put(f"streams.all_4hz.{name}", rate)
    c.mav.request_data_stream_send(c.sysid, 1, 0, 4, 0)  # stop
    c.idle(2.0)
    for name, rate in window(c, 5.0, heartbeats=True).items():
        obs.put(f"streams.all_stopped.{name}", rate)


def seq_heartbeat(c: VehicleClient, obs: Observations) -> None:
    hb = c.heartbeat()
    for k in ("type", "autopilot", "base_mode", "custom_mode", "system_status", "mavlink_version"):
        obs.put(f"heartbeat.{k}", getattr(hb, k))


def seq_message_interval(c: VehicleClient, obs: Observations) -> None:
    """SET/GET_MESSAGE_INTERVAL and REQUEST_MESSAGE; then the streams the flight needs."""
    ekf = MSG_IDS["EKF_STATUS_REPORT"]
    obs.put("interval.set_ekf_2hz.ack", c.command(511, ekf, 500_000))
    c.idle(1.0)
    for name, rate in window(c, 5.0, heartbeats=True).items():
        obs.put(f"interval.after_ekf_2hz.{name}", rate)
    c.mav.command_long_send(c.sysid, 1, 510, 0, ekf, 0, 0, 0, 0, 0, 0)
    reply = c.recv("MESSAGE_INTERVAL", 3.0, lambda m: m.message_id == ekf, fail=False)
    obs.put("interval.get.interval_us", None if reply is None else reply.interval_us)
    obs.put("interval.stop_ekf.ack", c.command(511, ekf, -1))
    obs.put("interval.heartbeat.ack", c.command(511, 0, 1_000_000))
    obs.put("interval.not_streamable.ack", c.command(511, 73, 100_000))
    for name, hz in FLIGHT_STREAMS.items():
        obs.put(f"interval.flight.{name}.ack", c.command(511, MSG_IDS[name], 1e6 / hz))
    c.idle(2.0)
    request_autopilot_version(c, obs)


def seq_params(c: VehicleClient, obs: Observations) -> None:
    """PARAM_REQUEST_READ of the parameters clients use; PARAM_SET echoes (C cast)."""
    for name in READ_PARAMS:
        obs.put(f"params.read.{name}", param_record(c.param_read(name), bytewise=False))
    obs.put("params.read.unknown", param_record(c.param_read("NO_SUCH_PARAM"), bytewise=False))
    obs.put("params.set.DISARM_DELAY", param_record(c.param_set("DISARM_DELAY", 10, 2), False))
    obs.put("params.set.FS_GCS_TIMEOUT", param_record(c.param_set("FS_GCS_TIMEOUT", 5.0, 9), False))
    obs.put("params.set.type_mismatch", param_record(c.param_set("DISARM_DELAY", 10.0, 9), False))


def seq_commands(c: VehicleClient, obs: Observations) -> None:
    """Unknown commands, and modes that need sticks or a mission."""
    obs.put("commands.unknown_long.ack", c.command(31010))
    for frame in (0, 2, 5, 6):
        obs.put(f"commands.unknown_int_frame{frame}.ack", c.command_int(31011, frame))
    for name, number in (("ACRO", 1), ("AUTO", 3), ("CIRCLE", 7), ("ALT_HOLD", 2)):
        obs.put(f"commands.mode_{name}.ack", c.command(176, 1, number))
        obs.put(f"commands.mode_{name}.mode", mode_of(c.heartbeat()))
    obs.put("commands.mode_STABILIZE.ack", c.command(176, 1, STABILIZE))


def seq_guided_takeoff(c: VehicleClient, obs: Observations) -> None:
    """GUIDED, arm once the EKF allows it, NAV_TAKEOFF 5 m."""
    result = None
    for _ in range(60):  # GUIDED needs a position estimate too: retry each vehicle second
        result = c.command(176, 1, GUIDED)
        if result == 0:
            break
        c.idle(1.0)
    obs.put("guided.set.ack", result)
    obs.put("guided.takeoff_disarmed.ack", c.command(22, 0, 0, 0, 0, 0, 0, 5.0))
    for _ in range(80):  # until the EKF allows it (the refusals are timing: not recorded)
        result = c.command(400, 1)
        if result == 0:
            break
        c.idle(1.0)
    obs.put("guided.arm.ack", result)
    c.mark(keep_log=True)
    c.idle(1.0)
    obs.put("guided.takeoff_no_alt.ack", c.command(22, 0, 0, 0, 0, 0, 0, 0.0))
    obs.put("guided.takeoff.ack", c.command(22, 0, 0, 0, 0, 0, 0, 5.0))
    reached = c.wait(
        lambda m: m.get_type() == "LOCAL_POSITION_NED" and abs(m.z + 5.0) < 0.3 and abs(m.vz) < 0.2,
        40.0,
        "climb to 5 m",
        fail=False,
    )
    c.idle(1.0)
    obs.put("guided.takeoff.reached_5m", reached is not None)
    hbs = logged(c, "HEARTBEAT")
    obs.put("guided.takeoff.modes", dedup(mode_of(m) for m in hbs))
    obs.put(
        "guided.takeoff.landed_states",
        dedup(m.landed_state for m in logged(c, "EXTENDED_SYS_STATE")),
    )
    obs.put("guided.takeoff.system_status", hbs[-1].system_status if hbs else None)


def _settle(c: VehicleClient) -> tuple[float, float, float]:
    return settle(c, HOLD_MASK)


def seq_setpoints(c: VehicleClient, obs: Observations) -> None:
    """GUIDED targets: position only (0x0FF8 with FORCE, 0x0DF8), MAVSDK's 0x09F8 with yaw,
    LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED, velocity (with its 3 s timeout), position +
    velocity, yaw rate, acceleration with FORCE (refused)."""

    def position_case(
        name: str,
        mask: int,
        frame: int,
        sent: tuple,
        target: tuple,
        yaw: float = 0.0,
        check_yaw: bool = False,
        once: bool = False,
    ) -> None:
        c.mark(keep_log=True)
        send = lambda: c.position_target(mask, frame, pos=sent, yaw=yaw)  # noqa: E731
        if once:  # position targets persist: one message is enough
            send()
        every = None if once else (1.0 / SP_HZ, send)
        got = c.wait(lambda m: near(c, target), 20.0, name, every=every, fail=False)
        obs.put(f"setpoints.{name}.reached", got is not None)
        if check_yaw:
            obs.put(f"setpoints.{name}.yaw_reached", abs(angle_diff(c.yaw(), yaw)) < 0.15)
        obs.put(f"setpoints.{name}.echo_type_mask", echo_mask(c))
        obs.put(f"setpoints.{name}.mode", mode_of(c.heartbeat()))

    n0, e0, d0 = _settle(c)
    position_case("pos_0FF8", 0x0FF8, 1, (n0 + 3.0, e0, d0), (n0 + 3.0, e0, d0), once=True)
    position_case("pos_0DF8", 0x0DF8, 1, (n0 + 3.0, e0 + 3.0, d0), (n0 + 3.0, e0 + 3.0, d0))
    position_case(
        "mavsdk_09F8", 0x09F8, 1, (n0, e0, d0), (n0, e0, d0), yaw=math.pi / 2, check_yaw=True
    )
    here = _settle(c)
    position_case(
        "local_offset_ned", 0x0DF8, 7, (2.0, 0.0, 0.0), (here[0] + 2.0, here[1], here[2]), once=True
    )
    here = _settle(c)
    yaw = c.yaw()
    fwd = (here[0] + 2.0 * math.cos(yaw), here[1] + 2.0 * math.sin(yaw), here[2])
    position_case("body_offset_ned", 0x0DF8, 9, (2.0, 0.0, 0.0), fwd, once=True)
    here = _settle(c)
    yaw = c.yaw()
    right = (here[0] - 2.0 * math.sin(yaw), here[1] + 2.0 * math.cos(yaw), here[2])
    position_case("body_ned", 0x0DF8, 8, (0.0, 2.0, 0.0), right, once=True)

    # velocity 1 m/s north for 2 s, then silence: still moving 1 s later, stopped by 6 s
    _settle(c)
    c.mark(keep_log=True)
    c.idle(2.0, every=(1.0 / SP_HZ, lambda: c.position_target(0x0DC7, vel=(1.0, 0.0, 0.0))))
    m = c.last["LOCAL_POSITION_NED"]
    obs.put("setpoints.vel_0DC7.moving_north", m.vx > 0.7 and abs(m.vy) < 0.3)
    obs.put("setpoints.vel_0DC7.echo_type_mask", echo_mask(c))
    c.idle(1.0)
    obs.put("setpoints.vel_0DC7.moving_1s_after", c.last["LOCAL_POSITION_NED"].vx > 0.5)
    c.idle(5.0)
    obs.put(
        "setpoints.vel_0DC7.stopped_6s_after",
        math.hypot(c.last["LOCAL_POSITION_NED"].vx, c.last["LOCAL_POSITION_NED"].vy) < 0.2,
    )

    # position + velocity
    here = _settle(c)
    tgt = (here[0], here[1] - 3.0, here[2])
    c.mark()
    ok = c.wait(
        lambda m: near(c, tgt, 0.6),
        20.0,
        "pos+vel",
        fail=False,
        every=(1.0 / SP_HZ, lambda: c.position_target(0x0DC0, pos=tgt, vel=(0.0, -0.5, 0.0))),
    )
    obs.put("setpoints.pos_vel_0DC0.reached", ok is not None)

    # yaw rate with a position target
    here = _settle(c)
    yaw0 = c.yaw()
    c.idle(3.0, every=(1.0 / SP_HZ, lambda: c.position_target(0x05F8, pos=here, yaw_rate=0.5)))
    obs.put("setpoints.yaw_rate_05F8.turned_positive", 0.5 < angle_diff(c.yaw(), yaw0) < 2.5)

    # acceleration with FORCE: refused; acceleration without: followed
    for name, mask in (("force_acc_0E3F", 0x0E3F), ("acc_0C3F", 0x0C3F)):
        here = _settle(c)
        c.idle(2.0, every=(1.0 / SP_HZ, lambda mask=mask: c.position_target(mask, acc=(1.0, 0, 0))))
        obs.put(f"setpoints.{name}.moved_north", c.position()[0] - here[0] > 0.5)


def seq_land(c: VehicleClient, obs: Observations) -> None:
    """Disarm refused in the air; NAV_LAND; ArduPilot disarms once landed."""
    _settle(c)
    disarm_in_air_then_land(c, obs, (0, 0, 0, 0, 0, 0, 0))


def seq_ground_disarm(c: VehicleClient, obs: Observations) -> None:
    """Armed in GUIDED on the ground, no takeoff: disarmed after DISARM_DELAY (10 s)."""
    obs.put("ground_disarm.guided.ack", c.command(176, 1, GUIDED))
    obs.put("ground_disarm.arm.ack", c.command(400, 1))
    c.heartbeat(3.0, lambda m: m.base_mode & 128, fail=False)
    armed_at = c.vt_s
    hb = c.heartbeat(30.0, lambda m: not m.base_mode & 128, fail=False)
    obs.put("ground_disarm.disarmed", hb is not None)
    obs.put("ground_disarm.after_5_to_15s", hb is not None and 5.0 < c.vt_s - armed_at < 15.0)


def run_all(c: VehicleClient) -> Observations:
    """Every ArduPilot sequence, in order, on one freshly booted vehicle."""
    obs = Observations("ardupilot")
    steps = [
        seq_arm_not_ready,
        seq_streams,
        seq_heartbeat,
        seq_message_interval,
        seq_params,
        seq_commands,
        seq_guided_takeoff,
        seq_setpoints,
        seq_land,
        seq_ground_disarm,
    ]
    return run_steps(c, obs, steps)

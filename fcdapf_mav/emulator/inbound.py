"""What an emulated vehicle does with each message it receives: the receive half of its MAVLink
endpoint (target filtering, signing, then one handler per message type).

Each handler is called with a CRC-valid, decoded message at the vehicle's current time and answers
at once on the link it came in on (acks never wait for a scheduler tick). Hostile content is
counted in :class:`~fcdapf_mav.emulator.vehicle.VehicleCounters`, never raised.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING

from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator.codec import DecodeError, Frame, SigningState, decode_frame, mavlink
from fcdapf_mav.emulator.commands import run_command
from fcdapf_mav.emulator.flavour import MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME
from fcdapf_mav.emulator.link import Link
from fcdapf_mav.emulator.params import ParamSetError, ParamTypeMismatch

if TYPE_CHECKING:
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle

log = logging.getLogger(__name__)

Msg = mavlink.MAVLink_message
"""A decoded pymavlink message."""

MAV_TYPE_GCS = 6

Handler = Callable[["EmulatedVehicle", Msg, Frame, Link], None]
"""What a handler is called with: the vehicle, the decoded message, its frame, its link."""


def _f(value: float) -> float:
    """A command parameter as a float with NaN kept (MAVSDK sends NaN for unused params)."""
    return float(value)


def handle_frame(v: EmulatedVehicle, frame: Frame, link: Link) -> None:
    """Process one CRC-valid frame read on ``link`` (never raises on hostile content)."""
    c = v.counters
    c.rx_frames += 1
    if frame.sysid == v.sysid and frame.compid == v.compid:
        c.rx_not_for_us += 1  # our own echo
        return
    if v.signing is not None:
        if not v.signing.accept(frame):
            c.rx_signing_rejected += 1
            return
        if frame.signed:  # only a verified sender may become the telemetry partner
            link.offer_partner(frame.src)
    handler = HANDLERS.get(frame.msgid)
    if handler is None:
        c.rx_unhandled += 1
        return
    try:
        msg = decode_frame(frame)
    except DecodeError:
        c.rx_malformed += 1
        return
    handler(v, msg, frame, link)


def _for_me(v: EmulatedVehicle, target_system: int, target_component: int | None = None) -> bool:
    if target_system not in (0, v.sysid):
        return False
    return target_component is None or target_component in (0, v.compid)


def _on_heartbeat(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    gcs_sysid = v.params.get("MAV_GCS_SYSID") if "MAV_GCS_SYSID" in v.params else None
    if msg.type == MAV_TYPE_GCS and (gcs_sysid is None or frame.sysid == int(gcs_sysid)):
        v.gcs_heartbeat_t = v.t_s
        v.gcs_lost = False


def _on_command_long(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    _command(v, msg.command, tuple(_f(x) for x in p), frame, link)


def _on_command_int(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    frames = v.flavour.command_int_frames
    if frames is not None and msg.frame not in frames:
        v.counters.commands_unsupported += 1
        v.ack(link, frame, msg.command, MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME)
        return
    p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
    _command(v, msg.command, tuple(_f(x) for x in p), frame, link)


def _command(
    v: EmulatedVehicle, command: int, p: tuple[float, ...], frame: Frame, link: Link
) -> None:
    v.counters.commands += 1
    v.ack(link, frame, command, run_command(v, command, p, link))


def _on_set_mode(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system):
        v.counters.rx_not_for_us += 1
        return
    result = v.request_mode(v.flavour.mode_from_set_mode(msg.base_mode, msg.custom_mode))
    if v.flavour.set_mode_ack_command is not None:
        v.ack(link, frame, v.flavour.set_mode_ack_command, result)


def _on_setpoint(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    v.flavour.on_setpoint(v, msg)


def _on_param_request_list(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    v.queue_param_list(link)


def _on_param_request_read(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    name = _param_name(msg.param_id)
    if msg.param_index >= 0:
        if msg.param_index >= len(v.params):
            v.counters.params_rejected += 1
            return
        name = v.params.names[msg.param_index]
    if name not in v.params:
        v.counters.params_rejected += 1
        return
    v.send_param(link, name)


def _on_param_set(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    name = _param_name(msg.param_id)
    if name not in v.params:
        v.counters.params_rejected += 1
        return
    try:
        v.params.set_from_wire(name, float(msg.param_value), int(msg.param_type))
    except ParamSetError as exc:
        v.counters.params_rejected += 1
        log.info("vehicle %d: PARAM_SET refused: %s", v.sysid, exc)
        if isinstance(exc, ParamTypeMismatch) and not v.flavour.answers_param_type_mismatch:
            return  # PX4 logs the mismatch and sends nothing
    v.send_param(link, name)


def _on_timesync(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if msg.tc1 == 0:
        v.send(link, "TIMESYNC", [int(v.t_s * 1e9), msg.ts1])


def _on_ping(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if msg.target_system == 0 and msg.target_component == 0:
        v.send(link, "PING", [msg.time_usec, msg.seq, frame.sysid, frame.compid])


def _on_setup_signing(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    key = bytes(msg.secret_key)
    if not any(key):
        v.set_signing(None)
        log.info("vehicle %d: signing disabled by SETUP_SIGNING", v.sysid)
        return
    state = SigningState(key, v.flavour.allow_unsigned)
    state.timestamp = max(state.timestamp, int(msg.initial_timestamp))
    v.set_signing(state)
    log.info("vehicle %d: signing key installed by SETUP_SIGNING", v.sysid)


def _on_request_data_stream(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        v.counters.rx_not_for_us += 1
        return
    names = tm.AP_DATA_STREAM_GROUPS.get(msg.req_stream_id)
    if names is None or not v.flavour.honours_request_data_stream:
        v.counters.rx_unhandled += 1
        return
    hz = float(msg.req_message_rate) if msg.start_stop else 0.0
    table = v.streams[id(link)]
    for name in names:
        table.set_rate(name, hz, now_s=v.t_s)


def _on_mission_request_list(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        return
    v.send(link, "MISSION_COUNT", [frame.sysid, frame.compid, 0, msg.mission_type])


def _on_mission_count(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        return
    # Missions are not emulated: refuse the upload as an autopilot without storage does.
    v.send(link, "MISSION_ACK", [frame.sysid, frame.compid, 3, msg.mission_type])


def _on_mission_clear_all(v: EmulatedVehicle, msg: Msg, frame: Frame, link: Link) -> None:
    if not _for_me(v, msg.target_system, msg.target_component):
        return
    v.send(link, "MISSION_ACK", [frame.sysid, frame.compid, 0, msg.mission_type])


def _param_name(raw: bytes | str) -> str:
    """A PARAM_* param_id as text (16 chars, NUL-padded unless exactly 16 long)."""
    if isinstance(raw, bytes):
        raw = raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]


HANDLERS: dict[int, Handler] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: _on_heartbeat,
    mavlink.MAVLINK_MSG_ID_COMMAND_LONG: _on_command_long,
    mavlink.MAVLINK_MSG_ID_COMMAND_INT: _on_command_int,
    mavlink.MAVLINK_MSG_ID_SET_MODE: _on_set_mode,
    mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: _on_setpoint,
    mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: _on_setpoint,
    mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: _on_param_request_list,
    mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: _on_param_request_read,
    mavlink.MAVLINK_MSG_ID_PARAM_SET: _on_param_set,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: _on_timesync,
    mavlink.MAVLINK_MSG_ID_PING: _on_ping,
    mavlink.MAVLINK_MSG_ID_SETUP_SIGNING: _on_setup_signing,
    mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: _on_request_data_stream,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: _on_mission_request_list,
    mavlink.MAVLINK_MSG_ID_MISSION_COUNT: _on_mission_count,
    mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: _on_mission_clear_all,
}


__all__ = ["HANDLERS", "handle_frame"]

"""MAVLink commands (COMMAND_LONG / COMMAND_INT) of an emulated vehicle: what each does, and the
result its COMMAND_ACK carries. Flavour differences come from the vehicle's ``Flavour``.

The MAV_CMD ids below are the emulator's own on purpose (an implementation independent of the
ground station's pymavlink, see ``codec.py``); ``tests/emulator/test_tables_match_pymavlink.py``
checks them against pymavlink.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator.codec import mavlink
from fcdapf_mav.emulator.flavour import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_FAILED,
    MAV_RESULT_UNSUPPORTED,
)
from fcdapf_mav.emulator.link import Link
from fcdapf_mav.emulator.modes import ModeKind

if TYPE_CHECKING:
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle

FORCE_MAGIC = 21196.0
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips the checks."""
CMD_NAV_LOITER_UNLIM = 17
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_GET_MESSAGE_INTERVAL = 510
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512
CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520


def _i(value: float, default: int = 0) -> int:
    """A command parameter as an int (NaN / inf -> ``default``)."""
    return int(value) if math.isfinite(value) else default


def run_command(v: EmulatedVehicle, command: int, p: tuple[float, ...], link: Link) -> int:
    """Carry out a COMMAND_LONG / COMMAND_INT (params 1-7, NaN kept) that came in on ``link``;
    returns the COMMAND_ACK result."""
    if command == CMD_COMPONENT_ARM_DISARM:
        force = p[1] == FORCE_MAGIC
        result = v.arm(force) if p[0] >= 0.5 else v.disarm(force)
    elif command == CMD_DO_SET_MODE:
        result = v.request_mode(v.flavour.mode_from_command(p[0], p[1], p[2]))
    elif command == CMD_NAV_TAKEOFF:
        result = v.flavour.takeoff(v, p[6])
    elif command == CMD_NAV_LAND:
        result = v.request_mode(v.flavour.mode_for(ModeKind.LAND))
    elif command == CMD_NAV_RETURN_TO_LAUNCH:
        result = v.request_mode(v.flavour.mode_for(ModeKind.RTL))
    elif command == CMD_NAV_LOITER_UNLIM:
        result = v.request_mode(v.flavour.mode_for(ModeKind.HOLD))
    elif command == CMD_SET_MESSAGE_INTERVAL:
        result = set_message_interval(v, link, _i(p[0], -1), p[1])
    elif command == CMD_GET_MESSAGE_INTERVAL:
        result = get_message_interval(v, link, _i(p[0], -1))
    elif command == CMD_REQUEST_MESSAGE:
        result = request_message(v, link, _i(p[0], -1), p[1])
    elif command == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        v.send_autopilot_version(link)
        result = MAV_RESULT_ACCEPTED
    else:
        v.counters.commands_unsupported += 1
        result = MAV_RESULT_UNSUPPORTED
    return result


def set_message_interval(v: EmulatedVehicle, link: Link, msgid: int, interval_us: float) -> int:
    """MAV_CMD_SET_MESSAGE_INTERVAL on ``link``: -1 stop, 0 default, > 0 interval in us."""
    d = tm.STREAMS_BY_ID.get(msgid)
    if d is None:
        return v.flavour.unstreamable_result
    if not math.isfinite(interval_us) or (
        d.name == "HEARTBEAT" and not v.flavour.heartbeat_interval_settable
    ):
        return MAV_RESULT_FAILED
    table = v.streams[id(link)]
    if interval_us < 0:
        table.set_rate(d.name, 0.0)
    elif interval_us == 0:
        table.set_default(d.name)
    else:
        table.set_rate(d.name, 1e6 / max(interval_us, 1000.0), now_s=v.t_s)
    return MAV_RESULT_ACCEPTED


def get_message_interval(v: EmulatedVehicle, link: Link, msgid: int) -> int:
    """MAV_CMD_GET_MESSAGE_INTERVAL: a MESSAGE_INTERVAL reply."""
    d = tm.STREAMS_BY_ID.get(msgid)
    interval = 0 if d is None else v.streams[id(link)].interval_us(d.name)
    v.send(link, "MESSAGE_INTERVAL", [max(0, msgid) & 0xFFFF, interval])
    return MAV_RESULT_ACCEPTED


def request_message(v: EmulatedVehicle, link: Link, msgid: int, p2: float) -> int:
    """MAV_CMD_REQUEST_MESSAGE: send it now if the vehicle can."""
    if msgid == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        v.send_autopilot_version(link)
        return MAV_RESULT_ACCEPTED
    if msgid == mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
        return get_message_interval(v, link, _i(p2, -1))
    d = tm.STREAMS_BY_ID.get(msgid)
    if d is not None and v.send_now(link, d.name):
        return MAV_RESULT_ACCEPTED
    return v.flavour.unknown_request_result


__all__ = [
    "FORCE_MAGIC",
    "get_message_interval",
    "request_message",
    "run_command",
    "set_message_interval",
]

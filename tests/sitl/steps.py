"""Client steps both autopilots' conformance sequences use (on vehicle time, see mavclient)."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from .mavclient import VehicleClient
from .observe import Observations, dedup, rate_class

SP_HZ = 10.0
"""Setpoint stream rate (vehicle Hz)."""
NOT_STREAMS = frozenset(
    {"STATUSTEXT", "COMMAND_ACK", "PARAM_VALUE", "MESSAGE_INTERVAL", "CURRENT_MODE"}
)
"""Replies and notices: not part of what a vehicle streams. PX4's CURRENT_MODE counts too: it
goes out on a mode change and otherwise at no rate it keeps (0.5 Hz in one 10 s window, fewer
than 2 in the next boot's)."""


def mode_of(hb: Any) -> list[int] | None:
    """[custom_mode, base_mode] of a HEARTBEAT: what a client reads the mode and armed from."""
    return None if hb is None else [int(hb.custom_mode), int(hb.base_mode)]


def window_rates(counts: Counter[str], window_s: float) -> dict[str, float]:
    """Rate class of every stream seen at least twice in ``window_s`` vehicle seconds (one
    sighting of a rarer message depends on where the window falls)."""
    return {
        name: rate_class(n, window_s)
        for name, n in sorted(counts.items())
        if n >= 2 and name not in NOT_STREAMS
    }


def window(c: VehicleClient, vehicle_s: float, heartbeats: bool = False) -> dict[str, float]:
    """``window_rates`` over the next ``vehicle_s`` vehicle seconds (counted in 1 Hz
    HEARTBEATs with ``heartbeats``, when nothing else tells the vehicle time)."""
    c.mark()
    if heartbeats:
        for _ in range(round(vehicle_s)):
            c.heartbeat(3.0)
    else:
        c.idle(vehicle_s)
    return window_rates(c.counts, vehicle_s)


def request_message(c: VehicleClient, msgid: int, name: str) -> tuple[int | None, Any]:
    """MAV_CMD_REQUEST_MESSAGE: its ack result and the message (which may come first)."""
    c.mav.command_long_send(c.sysid, 1, 512, 0, msgid, 0, 0, 0, 0, 0, 0)
    got: dict[str, Any] = {}

    def done(m: Any) -> bool:
        if m.get_type() == "COMMAND_ACK" and m.command == 512:
            got["ack"] = int(m.result)
        elif m.get_type() == name:
            got["msg"] = m
        return "ack" in got and ("msg" in got or got["ack"] != 0)

    c.wait(done, 3.0, f"REQUEST_MESSAGE({name})", fail=False)
    return got.get("ack"), got.get("msg")


CAPABILITY_BITS = (
    (2, "PARAM_FLOAT"),
    (8, "COMMAND_INT"),
    (16, "PARAM_ENCODE_BYTEWISE"),
    (128, "SET_POSITION_TARGET_LOCAL_NED"),
    (8192, "MAVLINK2"),
    (131072, "PARAM_ENCODE_C_CAST"),
)
"""AUTOPILOT_VERSION capability bits clients decide on (parameter encoding, command forms)."""


def capabilities(version: Any) -> dict[str, bool]:
    caps = int(version.capabilities)
    return {name: bool(caps & bit) for bit, name in CAPABILITY_BITS}


def request_autopilot_version(c: VehicleClient, obs: Observations) -> None:
    """The ``request_message.*`` cases: AUTOPILOT_VERSION asked for with REQUEST_MESSAGE (its ack,
    whether it came, the capability bits clients decide on), and the ack for an unknown id."""
    result, version = request_message(c, 148, "AUTOPILOT_VERSION")
    obs.put("request_message.autopilot_version.ack", result)
    obs.put("request_message.autopilot_version.sent", version is not None)
    if version is not None:
        for name, bit in capabilities(version).items():
            obs.put(f"request_message.autopilot_version.cap.{name}", bit)
    obs.put("request_message.unknown.ack", c.command(512, 9999))


def near(c: VehicleClient, target: tuple[float, float, float], tol: float = 0.5) -> bool:
    """Latest LOCAL_POSITION_NED within ``tol`` of ``target`` and nearly still."""
    m = c.last.get("LOCAL_POSITION_NED")
    return (
        m is not None and math.dist((m.x, m.y, m.z), target) < tol and math.hypot(m.vx, m.vy) < 0.3
    )


def settle(c: VehicleClient, mask: int) -> tuple[float, float, float]:
    """Hold the current position (setpoints of ``mask``) until the vehicle is still."""
    here = c.position()
    c.wait(
        lambda m: near(c, here, 1.0),
        15.0,
        "settle",
        every=(1.0 / SP_HZ, lambda: c.position_target(mask, pos=here)),
        fail=False,
    )
    return c.position()


def settle_still(
    c: VehicleClient, mask: int, still_mps: float = 0.05
) -> tuple[float, float, float]:
    """:func:`settle`, then hold there until the horizontal speed is below ``still_mps``: a case
    that measures a displacement from here must not measure the drift of the one before."""
    here = settle(c, mask)

    def still(m: Any) -> bool:
        q = c.last.get("LOCAL_POSITION_NED")
        return q is not None and math.hypot(q.vx, q.vy) < still_mps

    c.wait(
        still,
        15.0,
        "standstill",
        every=(1.0 / SP_HZ, lambda: c.position_target(mask, pos=here)),
        fail=False,
    )
    return c.position()


def echo_mask(c: VehicleClient) -> int | None:
    """The most frequent POSITION_TARGET_LOCAL_NED type_mask in the second half of the log."""
    echo = [m.type_mask for _, m in c.log if m.get_type() == "POSITION_TARGET_LOCAL_NED"]
    tail = echo[len(echo) // 2 :]
    return Counter(tail).most_common(1)[0][0] if tail else None


def mean_velocity(c: VehicleClient, last_s: float) -> tuple[float, float]:
    """Mean horizontal LOCAL_POSITION_NED velocity (m/s) over the log's last ``last_s``."""
    pts = [(t, m) for t, m in c.log if m.get_type() == "LOCAL_POSITION_NED"]
    if not pts:
        m = c.recv("LOCAL_POSITION_NED", 3.0)
        return float(m.vx), float(m.vy)
    t_end = pts[-1][0]
    tail = [m for t, m in pts if t >= t_end - last_s]
    return sum(m.vx for m in tail) / len(tail), sum(m.vy for m in tail) / len(tail)


def logged(c: VehicleClient, mtype: str) -> list[Any]:
    """Messages of ``mtype`` in the client's log since ``mark(keep_log=True)``."""
    return [m for _, m in c.log if m.get_type() == mtype]


def disarm_in_air_then_land(
    c: VehicleClient, obs: Observations, land_params: Sequence[float]
) -> None:
    """The ``land.*`` cases both autopilots answer the same way: DISARM refused in the air,
    MAV_CMD_NAV_LAND (``land_params``: its seven parameters as this autopilot's clients send
    them), then the modes, landed states and status seen until the vehicle disarms (60 s)."""
    obs.put("land.disarm_in_air.ack", c.command(400, 0))
    c.mark(keep_log=True)
    c.idle(2.5)  # the mode before the land in at least two 1 Hz heartbeats (one window missed it)
    obs.put("land.ack", c.command(21, *land_params))
    hb = c.heartbeat(60.0, lambda m: not m.base_mode & 128, fail=False)
    obs.put("land.disarmed", hb is not None)
    obs.put("land.modes", dedup(mode_of(m) for m in logged(c, "HEARTBEAT")))
    obs.put("land.landed_states", dedup(m.landed_state for m in logged(c, "EXTENDED_SYS_STATE")))
    obs.put("land.final_system_status", None if hb is None else hb.system_status)


Step = Callable[[VehicleClient, Observations], object] | tuple[str, Callable[[], object]]
"""A sequence ``seq_<name>(c, obs)`` (observed as ``<name>``), or ``(name, thunk)`` for one
that takes or gives more than the client and the record."""


def run_steps(c: VehicleClient, obs: Observations, steps: Sequence[Step]) -> Observations:
    """Run the sequences in order, each observed under its own name (``obs.begin``), so that
    every case is filed under the sequence that produced it."""
    for step in steps:
        if isinstance(step, tuple):
            name, run = step
        else:
            name, run = step.__name__.removeprefix("seq_"), partial(step, c, obs)
        obs.begin(name)
        run()
    obs.begin(None)
    return obs


__all__ = [
    "SP_HZ",
    "Step",
    "capabilities",
    "disarm_in_air_then_land",
    "echo_mask",
    "logged",
    "mean_velocity",
    "mode_of",
    "near",
    "request_autopilot_version",
    "request_message",
    "run_steps",
    "settle",
    "window",
    "window_rates",
]

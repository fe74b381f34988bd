"""Hostile datagrams: what a stranger on the machine can send to a ground station or a vehicle.

Each kind is a pure builder ``(rng, ids) -> bytes``; the relay sends them from sockets of its own
(optionally many, so the target sees many source ports). Valid frames are built with pymavlink so
they parse exactly as a real sender's would.

Kinds:

* ``random``: 1..280 random bytes (may contain start markers).
* ``truncated``: a MAVLink 2 header claiming a long payload followed by nothing or a few bytes,
  or a valid frame cut short — what leaves a naive parser waiting mid-frame.
* ``foreign``: valid MAVLink 2 HEARTBEATs from other system ids (``sysid`` or 100..254).
* ``spoof_heartbeat``: a HEARTBEAT with the vehicle's own system id (learned from its traffic,
  else ``sysid``, else 1) showing PX4 AUTO.LAND (custom_mode 100925440), armed.
* ``disarm``: COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (400) param1 0, param2 21196 (forced)
  from system ``sysid`` (default 200) to the vehicle's system id.
* ``mixed``: each datagram one of the kinds above, chosen at random.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.relay.errors import RelayConfigError, from_plan_mapping

KINDS = ("random", "truncated", "foreign", "spoof_heartbeat", "disarm", "mixed")
TARGETS = ("gcs", "vehicle")
PX4_AUTO_LAND = 100925440
"""PX4 custom_mode of AUTO.LAND (main 4, sub 6)."""
FORCE_MAGIC = 21196.0
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces the change, also in flight."""
DISARM_SYSID = 200
MAX_SOURCE_PORTS = 4096


@dataclass(frozen=True)
class InjectSpec:
    """One injection burst."""

    kind: str
    """One of ``KINDS``."""
    count: int
    """Datagrams to send."""
    target: str = "gcs"
    """``gcs``: the ground station's port; ``vehicle``: the vehicle's address (last seen)."""
    rate_hz: float | None = None
    """Datagrams per wall second; None: as fast as the relay's loop sends them."""
    source_ports: int = 1
    """Distinct source sockets to send from, used in turn."""
    sysid: int | None = None
    """Source system id for ``foreign`` / ``disarm``; the spoofed id for ``spoof_heartbeat``
    when the vehicle's own is not known yet."""
    target_sysid: int | None = None
    """``disarm``: the system addressed (default: the vehicle's, else 1)."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise RelayConfigError("kind", self.kind, f"one of {list(KINDS)}")
        _check_int("count", self.count, 1, 10_000_000)
        if self.target not in TARGETS:
            raise RelayConfigError("target", self.target, "'gcs' or 'vehicle'")
        if self.rate_hz is not None:
            r = self.rate_hz
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r):
                raise RelayConfigError("rate_hz", r, "a number > 0 (datagrams per second)")
            if r <= 0:
                raise RelayConfigError("rate_hz", r, "a number > 0 (datagrams per second)")
        _check_int("source_ports", self.source_ports, 1, MAX_SOURCE_PORTS)
        for name in ("sysid", "target_sysid"):
            if getattr(self, name) is not None:
                _check_int(name, getattr(self, name), 1, 255)

    @classmethod
    def from_mapping(cls, where: str, data: object) -> InjectSpec:
        """A spec from a plan mapping; errors carry the key path."""
        return from_plan_mapping(
            cls, where, data, expected="a mapping with kind and count", required=("kind", "count")
        )


@dataclass
class Ids:
    """What the builders know about the link: the vehicle's id, if learned, and the spec."""

    vehicle_sysid: int | None
    spec: InjectSpec


class FrameFactory:
    """pymavlink encoders, one per source system id, with their own sequence numbers."""

    def __init__(self) -> None:
        self._mavs: dict[int, mavlink2.MAVLink] = {}

    def mav(self, sysid: int, compid: int = 1) -> mavlink2.MAVLink:
        key = sysid << 8 | compid
        m = self._mavs.get(key)
        if m is None:
            m = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
            self._mavs[key] = m
        return m


def _random(rng: random.Random, ids: Ids, ff: FrameFactory) -> bytes:
    return rng.randbytes(rng.randint(1, 280))


def _truncated(rng: random.Random, ids: Ids, ff: FrameFactory) -> bytes:
    if rng.random() < 0.5:
        # A header claiming 200..255 payload bytes, then 0..20 of them.
        header = bytes((0xFD, rng.randint(200, 255), 0, 0, rng.randrange(256), 1, 1, 0, 0, 0))
        return header + rng.randbytes(rng.randint(0, 20))
    frame = _foreign(rng, ids, ff)
    return frame[: rng.randint(1, len(frame) - 1)]


def _foreign(rng: random.Random, ids: Ids, ff: FrameFactory) -> bytes:
    sysid = ids.spec.sysid
    if sysid is None:
        sysid = rng.randint(100, 254)
        if sysid == ids.vehicle_sysid:
            sysid = 99
    msg = mavlink2.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)
    return msg.pack(ff.mav(sysid))


def _spoof_heartbeat(rng: random.Random, ids: Ids, ff: FrameFactory) -> bytes:
    sysid = ids.vehicle_sysid or ids.spec.sysid or 1
    # type quadrotor, autopilot PX4, custom mode enabled + armed, AUTO.LAND, ACTIVE
    msg = mavlink2.MAVLink_heartbeat_message(2, 12, 1 | 128, PX4_AUTO_LAND, 4, 3)
    return msg.pack(ff.mav(sysid))


def _disarm(rng: random.Random, ids: Ids, ff: FrameFactory) -> bytes:
    src = ids.spec.sysid or DISARM_SYSID
    target = ids.spec.target_sysid or ids.vehicle_sysid or 1
    msg = mavlink2.MAVLink_command_long_message(
        target, 1, 400, 0, 0.0, FORCE_MAGIC, 0.0, 0.0, 0.0, 0.0, 0.0
    )
    return msg.pack(ff.mav(src, 190))


BUILDERS: dict[str, Callable[[random.Random, Ids, FrameFactory], bytes]] = {
    "random": _random,
    "truncated": _truncated,
    "foreign": _foreign,
    "spoof_heartbeat": _spoof_heartbeat,
    "disarm": _disarm,
}
_MIXED = tuple(BUILDERS)


def build(kind: str, rng: random.Random, ids: Ids, ff: FrameFactory) -> tuple[str, bytes]:
    """One datagram of ``kind``; returns (the concrete kind, bytes)."""
    if kind == "mixed":
        kind = _MIXED[rng.randrange(len(_MIXED))]
    return kind, BUILDERS[kind](rng, ids, ff)


def _check_int(name: str, value: object, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise RelayConfigError(name, value, f"an integer in {low}..{high}")

"""Autopilot dialects: what differs between PX4 and ArduPilot on the wire (modes, takeoff, checks).

``base.Dialect`` is the protocol; each autopilot is a module defining one (``px4``,
``ardupilot``); this package lists them. A new autopilot is a new module and a line in
:data:`DIALECTS`.
"""

from fcdapf_mav.gcs.dialects.ardupilot import ARDUPILOT
from fcdapf_mav.gcs.dialects.base import Dialect
from fcdapf_mav.gcs.dialects.px4 import PX4

DIALECTS: dict[str, Dialect] = {d.name: d for d in (PX4, ARDUPILOT)}
"""Every dialect by its name (the mission's ``autopilot``)."""


def get_dialect(name: str) -> Dialect:
    """Dialect by name ('px4', 'ardupilot')."""
    try:
        return DIALECTS[name]
    except KeyError:
        raise ValueError(
            f"unknown autopilot dialect {name!r}; expected one of {sorted(DIALECTS)}"
        ) from None


def dialect_for(autopilot: int) -> Dialect:
    """Dialect of a HEARTBEAT ``autopilot`` value; PX4 for anything unknown (MAVSDK does too)."""
    for d in DIALECTS.values():
        if d.autopilot == autopilot:
            return d
    return PX4


__all__ = ["DIALECTS", "Dialect", "dialect_for", "get_dialect"]

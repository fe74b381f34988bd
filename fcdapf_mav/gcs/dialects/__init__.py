"""Autopilot dialects: what differs between PX4 and ArduPilot on the wire (modes, takeoff, checks).

A new autopilot is a new module registering an :class:`~fcdapf_mav.gcs.dialects.base.Dialect`.
"""

from fcdapf_mav.gcs.dialects.base import DIALECTS, Dialect, dialect_for, get_dialect

__all__ = ["DIALECTS", "Dialect", "dialect_for", "get_dialect"]

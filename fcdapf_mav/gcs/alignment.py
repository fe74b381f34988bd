"""Placing a real vehicle's local frame on the map: where its LOCAL_POSITION_NED origin lies.

PX4 and ArduPilot put the local origin where their estimator started, so each vehicle of a
mission with a ``home`` reports positions in a frame of its own. The offset of that origin on the
map comes from one GLOBAL_POSITION_INT against the LOCAL_POSITION_NED of the same moment.

Both are needed: without a global position the offset is unknown, and a ground station that
flew on anyway would send every setpoint of that vehicle misplaced by its start position (PX4
SIH reports its pre-arm checks passing up to half a second before its first GLOBAL_POSITION_INT;
ArduPilot reports latitude and longitude 0 until its position is known). So the alignment waits
for both, and stops the run with the reason when they do not come.
"""

from __future__ import annotations

import logging
import math
from threading import Event

import numpy as np

from fcdapf_mav.gcs.clock import Clock, wait_until
from fcdapf_mav.gcs.errors import LinkError, VehicleTimeout
from fcdapf_mav.gcs.links.base import VehicleLink
from fcdapf_mav.gcs.telemetry import VehicleState
from fcdapf_mav.geo import GeoPoint
from fcdapf_mav.logs.frames import estimate_local_origin
from fcdapf_mav.logs.tracks import FRAME_ALIGN_SNAP_M

logger = logging.getLogger(__name__)


def has_global_position(s: VehicleState) -> bool:
    """A GLOBAL_POSITION_INT with a real position (not ArduPilot's 0, 0 before it has one) and
    a LOCAL_POSITION_NED."""
    return (
        s.has_position
        and math.isfinite(s.lat_deg)
        and math.isfinite(s.lon_deg)
        and not (s.lat_deg == 0.0 and s.lon_deg == 0.0)
    )


def align_to_map(
    link: VehicleLink, home: GeoPoint, clock: Clock, timeout_s: float, interrupted: Event
) -> tuple[float, float]:
    """Wait for a global and a local position, set ``link.frame_offset_ne_m``, return it.

    Raises:
        VehicleTimeout: no usable global position within ``timeout_s`` (vehicle time).
        LinkError: the run was interrupted while waiting.
    """
    name = link.config.name
    if not wait_until(
        clock, lambda: has_global_position(link.state()), timeout_s, None, interrupted
    ):
        if interrupted.is_set():
            raise LinkError("interrupted while waiting for a global position", name)
        raise VehicleTimeout(
            name,
            "a global position (GLOBAL_POSITION_INT) and a local one (LOCAL_POSITION_NED) to "
            "place its local frame on the map",
            timeout_s,
            link.state().describe(),
        )
    s = link.state()
    off = estimate_local_origin(
        home,
        np.array([s.lat_deg]),
        np.array([s.lon_deg]),
        (s.pos_ned_m[:2] - np.array(link.frame_offset_ne_m))[None],
    )
    if np.all(np.abs(off) < FRAME_ALIGN_SNAP_M):
        off = np.zeros(2)
    link.frame_offset_ne_m = (float(off[0]), float(off[1]))
    logger.info("%s: local origin at N%.2f E%.2f m of the map", name, *link.frame_offset_ne_m)
    return link.frame_offset_ne_m

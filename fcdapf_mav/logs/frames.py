"""Alignment of each vehicle's local frame to the map.

Everything internal is local NED in metres in the *map frame* (the frame the planner and the
emulator share). A real autopilot reports ``LOCAL_POSITION_NED`` relative to its own EKF origin,
which for several PX4 or ArduPilot SITL instances is a different point per vehicle; its
``GLOBAL_POSITION_INT`` is absolute. The offset of a vehicle's local frame in the map frame is
therefore estimated from pairs of (global, local) samples taken at rest.

The geographic <-> local NED projection itself (PX4's ``map_projection``) and ``GeoPoint`` live
in :mod:`fcdapf_mav.geo`.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.geo import GeoPoint, geo_to_ned


def estimate_local_origin(
    ref: GeoPoint,
    global_lat_deg: np.ndarray,
    global_lon_deg: np.ndarray,
    local_ne_m: np.ndarray,
    speed_m_s: np.ndarray | None = None,
    at_rest_m_s: float = 0.2,
) -> np.ndarray:
    """Horizontal position (N, E) in metres of a vehicle's local-frame origin around ``ref``.

    Args:
        ref: geographic reference of the map frame.
        global_lat_deg, global_lon_deg: (K,) samples of GLOBAL_POSITION_INT.
        local_ne_m: (K, 2) LOCAL_POSITION_NED north/east at the same instants (nearest samples).
        speed_m_s: (K,) ground speed; only samples slower than ``at_rest_m_s`` are used when
            there are any, since time skew between the two messages matters only when moving.

    Returns:
        (2,) median of ``project(global) - local``.
    """
    lat = np.asarray(global_lat_deg, np.float64)
    if lat.size == 0:
        raise ValueError("need at least one (global, local) pair to align a local frame")
    ne = geo_to_ned(ref, lat, global_lon_deg)[..., :2]
    diff = ne - np.asarray(local_ne_m, np.float64)
    if speed_m_s is not None:
        rest = np.asarray(speed_m_s) < at_rest_m_s
        if rest.any():
            diff = diff[rest]
    return np.median(diff, axis=0)

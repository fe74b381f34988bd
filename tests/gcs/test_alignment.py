"""A vehicle's local frame is placed on the map only from a real global position."""

from __future__ import annotations

import math

import numpy as np

from fcdapf_mav.gcs.alignment import has_global_position
from fcdapf_mav.gcs.telemetry import VehicleState


def test_a_global_position_counts_only_with_a_local_one_and_not_at_zero_zero() -> None:
    s = VehicleState(name="green")
    assert not has_global_position(s)
    s = s.with_(local_t_s=1.0, pos_ned_m=np.zeros(3))
    assert not has_global_position(s)  # no GLOBAL_POSITION_INT yet (PX4 SIH just after boot)
    assert not has_global_position(s.with_(lat_deg=0.0, lon_deg=0.0))  # ArduPilot before a fix
    assert not has_global_position(s.with_(lat_deg=47.39, lon_deg=math.nan))
    assert has_global_position(s.with_(lat_deg=47.39, lon_deg=8.54))

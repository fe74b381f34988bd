"""Decoding vehicle telemetry into the ground station's state: hostile values are dropped."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.gcs.telemetry import VehicleState, decode_into

MAV = mavlink2.MAVLink(None, 1, 1)


def _decoded(msg):
    """The message as a receiver sees it (packed and parsed, source system 1)."""
    return MAV.parse_char(msg.pack(MAV))


def test_position_is_taken_in_the_map_frame() -> None:
    msg = _decoded(mavlink2.MAVLink_local_position_ned_message(1000, 1.0, 2.0, -3.0, 0.5, 0, 0))
    s = decode_into(VehicleState(name="v1", sysid=1), msg, 1.0, (10.0, 20.0))
    assert s is not None
    np.testing.assert_allclose(s.pos_ned_m, [11.0, 22.0, -3.0])
    assert s.local_boot_ms == 1000 and s.rejected == 0


def test_nan_position_is_dropped_and_counted_keeping_the_last_good_state() -> None:
    good = _decoded(mavlink2.MAVLink_local_position_ned_message(1000, 1.0, 2.0, -3.0, 0, 0, 0))
    s = decode_into(VehicleState(name="v1", sysid=1), good, 1.0, (0.0, 0.0))
    bad_pos = _decoded(
        mavlink2.MAVLink_local_position_ned_message(1020, math.nan, 2.0, -3.0, 0, 0, 0)
    )
    s = decode_into(s, bad_pos, 1.02, (0.0, 0.0))
    bad_vel = _decoded(mavlink2.MAVLink_local_position_ned_message(1040, 1, 2, -3, math.inf, 0, 0))
    s = decode_into(s, bad_vel, 1.04, (0.0, 0.0))
    assert s.rejected == 2
    np.testing.assert_allclose(s.pos_ned_m, [1.0, 2.0, -3.0])
    assert s.local_boot_ms == 1000  # the stale sample's time, so staleness stays visible


def test_with_is_dataclasses_replace_and_refuses_unknown_fields() -> None:
    s = VehicleState(name="green", sysid=3, packets=10)
    changes = {"packets": 11, "lost": 2, "pos_ned_m": np.array([1.0, 2.0, -3.0]), "link_ok": True}
    fast, slow = s.with_(**changes), dataclasses.replace(s, **changes)
    for f in dataclasses.fields(VehicleState):
        np.testing.assert_array_equal(getattr(fast, f.name), getattr(slow, f.name), f.name)
    assert s.packets == 10 and s.lost == 0  # the original is unchanged
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.packets = 1  # type: ignore[misc]
    with pytest.raises(TypeError, match="no field pakcets"):
        s.with_(pakcets=1)

"""The ``formation`` block of ``summary.json``: the one detector over hand-made flight records."""

from __future__ import annotations

import numpy as np
import pytest

from fcdapf_mav.logs.context import ExportContext
from fcdapf_mav.logs.summary import formation_summary
from fcdapf_mav.logs.tracks import FlightRecord, VehicleTrack

GOALS = {1: (0.0, 0.0), 2: (0.0, 10.0)}
CTX = ExportContext(
    names={1: "a", 2: "b"}, goals_ne_m=GOALS, tolerance_m=1.0, settle_speed_m_s=0.3, dwell_s=1.0
)


def _track(sid: int, t: np.ndarray, north_m: np.ndarray) -> VehicleTrack:
    """A vehicle on the line east = its slot's east, at ``north_m`` (m) relative to its slot."""
    pos = np.zeros((t.size, 3))
    pos[:, 0] = GOALS[sid][0] + north_m
    pos[:, 1] = GOALS[sid][1]
    pos[:, 2] = -10.0
    vel = np.zeros((t.size, 3))
    vel[:, 0] = np.gradient(north_m, t)
    return VehicleTrack(sysid=sid, name=CTX.name_of(sid), t_s=t, pos_ned_m=pos, vel_ned_m_s=vel)


def _record(tracks: list[VehicleTrack], planning_start_s: float | None = 2.0) -> FlightRecord:
    return FlightRecord(
        start_unix_s=0.0,
        duration_s=float(max(tr.t_s[-1] for tr in tracks)),
        vehicles={tr.sysid: tr for tr in tracks},
        obstacles={},
        planning_start_s=planning_start_s,
        planning_end_s=None,
        planning_start_source="STATUSTEXT",
        home=None,
        message_counts={},
    )


def _approach(t: np.ndarray, arrive_s: float, speed_m_s: float = 2.0) -> np.ndarray:
    """North offset (m) of a vehicle flying to its slot at ``speed_m_s``, there at ``arrive_s``."""
    return np.maximum(arrive_s - t, 0.0) * speed_m_s


def test_first_formed_settled_and_held_fraction() -> None:
    t = np.arange(0.0, 20.0 + 1e-9, 0.1)
    a = _approach(t, 6.0)
    b = _approach(t, 8.0)
    # b is pushed 3 m off its slot for 10-12 s, then settles again
    b = b + np.where((t >= 10.0) & (t < 12.0), 3.0, 0.0)
    f = formation_summary(_record([_track(1, t, a), _track(2, t, b)]), CTX)
    # b within 1 m of its slot from 7.5 s, but faster than 0.3 m/s until it stops at 8 s
    assert f["first_formed_s"] == pytest.approx(8.0 - 2.0, abs=0.11)  # gradient smear
    assert f["reached_at_s"] == pytest.approx(8.0, abs=0.11)
    assert f["settled_s"] == pytest.approx(12.0 - 2.0, abs=0.11)
    # broken for ~2 s (+ one sample each edge where the gradient smears) of 12 s since formed
    assert f["held_fraction"] == pytest.approx(1.0 - 2.1 / 12.0, abs=0.02)
    assert f["formed_at_end"] is True and f["absent"] == []


def test_never_formed_and_slots_unknown() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    rec = _record([_track(1, t, _approach(t, 3.0)), _track(2, t, np.full(t.size, 5.0))])
    f = formation_summary(rec, CTX)
    assert f["first_formed_s"] is None and f["settled_s"] is None and f["held_fraction"] is None
    assert f["reason"] == "formation not reached" and f["formed_at_end"] is False
    g = formation_summary(rec, ExportContext(goals_ne_m={1: (0.0, 0.0)}))
    assert g["first_formed_s"] is None and "slots unknown" in g["reason"]


def test_a_vehicle_whose_reports_stop_is_left_out() -> None:
    t = np.arange(0.0, 20.0, 0.1)
    lost = t <= 9.0
    a = _track(1, t, _approach(t, 6.0))
    b = _track(2, t[lost], np.full(int(lost.sum()), 8.0))  # far from its slot, lost at 9 s
    f = formation_summary(_record([a, b], planning_start_s=None), CTX)
    assert f["absent"] == ["b"]
    assert f["first_formed_s"] == pytest.approx(9.05, abs=0.06)  # a alone, from b's loss on
    assert f["settled_s"] == f["first_formed_s"]

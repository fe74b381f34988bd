"""The scheduler fills a vehicle's status only on the ticks a status stream is due: every stream
marked ``status=False`` must read kinematic fields only, and ``fill_kinematics`` must write
exactly those fields."""

from __future__ import annotations

import dataclasses

import pytest

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.emulator import emulated_vehicles
from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator.snapshot import PARTS, fill_kinematics, fill_snapshot


class _Poison:
    """A field value no encoder can use: any arithmetic, comparison, format or test raises."""

    def _fail(self, *_a: object, **_k: object) -> None:
        raise AssertionError("a status field was read")

    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _fail
    __truediv__ = __rtruediv__ = __and__ = __rand__ = __or__ = __ror__ = _fail
    __lt__ = __le__ = __gt__ = __ge__ = __bool__ = __int__ = __float__ = _fail
    __index__ = __iter__ = __round__ = __neg__ = __format__ = _fail


POISON = _Poison()
FIELDS = [f.name for f in dataclasses.fields(tm.Snapshot)]


def _at_a_flying_vehicle(take):
    """``take(vehicle)`` under the emulator's lock, one vehicle 2 s into a take-off (booted:
    position valid); returns what it returns."""
    with emulated_vehicles(n=1, clock="manual") as fleet:
        emu = fleet.emulator
        emu.advance(2.5)  # boot: position valid

        def go(e) -> None:
            v = e.vehicles[0]
            v.arm(force=True)
            v.set_behaviour(Behaviour.TAKEOFF, alt_m=4.0)

        emu.call(go)
        emu.advance(2.0)
        return emu.call(lambda e: take(e.vehicles[0]))


def _flying_vehicle_snapshots():
    """A full and a kinematic-only snapshot of one flying emulated vehicle at the same tick; the
    kinematic one starts with every field poisoned."""

    def take(v):
        full = tm.Snapshot()
        fill_snapshot(v, full)
        kin = tm.Snapshot(**{name: POISON for name in FIELDS})
        fill_kinematics(v, kin)
        return full, kin

    return _at_a_flying_vehicle(take)


def test_fill_kinematics_writes_exactly_the_kinematic_fields():
    full, kin = _flying_vehicle_snapshots()
    written = {name for name in FIELDS if getattr(kin, name) is not POISON}
    assert written == set(tm.KINEMATIC_FIELDS)
    for name in tm.KINEMATIC_FIELDS:
        assert getattr(kin, name) == getattr(full, name), name
    assert full.down_m < -1.0  # it was flying: the comparison is about real numbers


@pytest.mark.parametrize("defn", [d for d in tm.STREAMS if not d.status], ids=lambda d: d.name)
def test_a_kinematic_stream_reads_no_status_field(defn):
    full, kin = _flying_vehicle_snapshots()
    # repr: ALTITUDE's terrain altitude is NaN, which equals no other NaN
    assert repr(defn.encode(kin)) == repr(defn.encode(full))


def test_the_status_streams_do_read_status():
    """The flag is not vacuous: each stream marked ``status=True`` fails on a poisoned status."""
    full, kin = _flying_vehicle_snapshots()
    for defn in (d for d in tm.STREAMS if d.status):
        with pytest.raises((AssertionError, TypeError)):
            values = defn.encode(kin)
            assert values == defn.encode(full)


# --- the parts of a snapshot: a status stream is encoded from the parts it reads ---------------
def _flying_vehicle_parts():
    """A full snapshot of one flying vehicle, and per part a snapshot that starts poisoned and
    has only the motion and that part filled (same tick)."""

    def take(v):
        full = tm.Snapshot()
        fill_snapshot(v, full)
        only = {
            part: _filled_with(v, dict.fromkeys((tm.PART_KIN, part))) for part in tm.SNAPSHOT_PARTS
        }
        return v, full, only

    return _at_a_flying_vehicle(take)


CONSTANTS = {"mav_type"}
"""Snapshot fields no part writes: the same for every vehicle (a quadrotor)."""


def _filled_with(v, parts):
    """A snapshot of ``v`` with only ``parts`` filled; every other field but the constants
    poisoned."""
    snap = tm.Snapshot(**{name: POISON for name in FIELDS if name not in CONSTANTS})
    for p in parts:
        PARTS[p](v, snap)
    return snap


def test_the_parts_fill_disjoint_fields_that_make_up_the_whole_snapshot():
    v, full, only = _flying_vehicle_parts()
    written = {
        part: {n for n in FIELDS if getattr(snap, n) is not POISON}
        - tm.KINEMATIC_FIELDS
        - CONSTANTS
        for part, snap in only.items()
        if part != tm.PART_KIN
    }
    for part, fields in written.items():
        assert fields, f"part {part!r} writes no field"
        for other, more in written.items():
            if other != part:
                assert not fields & more, (part, other, fields & more)
    everything = _filled_with(v, tm.SNAPSHOT_PARTS)
    all_written = {n for n in FIELDS if getattr(everything, n) is not POISON} - CONSTANTS
    assert all_written == tm.KINEMATIC_FIELDS.union(*written.values())
    assert all_written == set(FIELDS) - CONSTANTS
    for name in all_written:
        assert repr(getattr(everything, name)) == repr(getattr(full, name)), name


@pytest.mark.parametrize("defn", [d for d in tm.STREAMS if d.status], ids=lambda d: d.name)
def test_a_status_stream_reads_only_the_parts_it_names(defn):
    v, full, _ = _flying_vehicle_parts()
    assert list(defn.reads) == [p for p in tm.SNAPSHOT_PARTS if p in defn.reads]  # in order
    assert defn.encode(_filled_with(v, defn.reads)) == defn.encode(full)
    # and it does read each: without any one of them it fails on the poison
    for missing in defn.reads:
        rest = [p for p in defn.reads if p != missing]
        with pytest.raises((AssertionError, TypeError)):
            values = defn.encode(_filled_with(v, rest))
            assert values == defn.encode(full)

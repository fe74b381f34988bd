"""Cuts (API and plan), restore, and plan schedules in wall time and in vehicle time."""

from __future__ import annotations

import pytest

from fcdapf_mav.relay import Faults, RelayStateError, plan_from_data

from .helpers import Frames, debug_values, parse, pump


def test_cut_for_good_then_restore(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port])
    f = Frames(1)
    pump(relay, "v0", vehicle, [f.debug(0)])
    side = gcs.recv()[1]
    relay.cut("v0")
    pump(relay, "v0", vehicle, [f.debug(i) for i in range(1, 21)])
    pump(relay, "v0", gcs, [Frames(255).heartbeat()] * 5, "to_vehicle")
    c = relay.counters()["v0"]
    assert (c.to_gcs.cut, c.to_vehicle.cut) == (20, 5)
    assert gcs.drain() == [] and vehicle.drain() == []
    relay.restore("v0")
    pump(relay, "v0", vehicle, [f.debug(21)])
    assert debug_values([gcs.recv()[0]]) == [21]
    gcs.send(b"x", side)
    assert vehicle.recv()[0] == b"x"
    starts, ends = relay.events("cut_start"), relay.events("cut_end")
    assert [(e["direction"], e["for_s"], e["source"]) for e in starts] == [
        ("to_gcs", None, "api"),
        ("to_vehicle", None, "api"),
    ]
    assert [(e["direction"], e["dropped"], e["reason"]) for e in ends] == [
        ("to_gcs", 20, "restore"),
        ("to_vehicle", 5, "restore"),
    ]


def test_cut_one_direction_and_one_link(relay_factory, peers):
    g0, g1, v0, v1 = peers(), peers(), peers(), peers()
    relay = relay_factory([g0.port, g1.port])
    relay.cut(0, direction="to_gcs")
    pump(relay, "v0", v0, [Frames(1).heartbeat()])
    pump(relay, "v1", v1, [Frames(2).heartbeat()])
    assert g1.recv()[0]  # the other link is untouched
    g0.send(b"hello", relay.gcs_side_address(0))
    assert v0.recv()[0] == b"hello"  # the other direction is untouched
    assert g0.drain() == []
    assert relay.counters()["v0"].to_gcs.cut == 1


def test_timed_cut_ends_by_itself(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port])
    relay.cut(0, seconds=0.2)
    assert relay.wait_for(lambda r: bool(r.events("cut_end")), 5.0)
    ends = relay.events("cut_end")
    assert [e["reason"] for e in ends] == ["expired", "expired"]
    starts = relay.events("cut_start")
    assert ends[0]["t_wall_s"] - starts[0]["t_wall_s"] >= 0.2
    pump(relay, "v0", vehicle, [Frames(1).heartbeat()])
    assert gcs.recv()[0]


def test_a_cut_also_loses_what_is_in_flight(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port], links={0: {"to_gcs": (Faults(delay_ms=300),)}})
    pump(relay, "v0", vehicle, [Frames(1).debug(i) for i in range(10)])
    relay.cut(0)
    assert relay.wait_for(lambda r: r.pending() == 0, 5.0)
    c = relay.counters()["v0"].to_gcs
    assert (c.cut, c.tx_datagrams) == (10, 0)


def test_vehicle_clock_cut_needs_vehicle_time(relay_factory, peers):
    relay = relay_factory([peers().port])
    with pytest.raises(RelayStateError, match="no vehicle time heard yet"):
        relay.cut(0, seconds=1, clock="vehicle")


def test_plan_in_wall_time(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    plan = plan_from_data(
        {
            "events": [
                {"at_s": 0.0, "link": "v0", "faults": {"to_gcs": {"drop": 1.0}}},
                {"at_s": 1.0, "link": "v0", "faults": {"to_gcs": []}},
                {"at_s": 1.0, "link": "v0", "cut": {"for_s": 0.2, "direction": "to_vehicle"}},
            ]
        }
    )
    relay = relay_factory([gcs.port], plan=plan)
    pump(relay, "v0", vehicle, [Frames(1).heartbeat()] * 5)  # in force from the start
    assert relay.counters()["v0"].to_gcs.dropped == 5
    assert relay.wait_for(lambda r: len(r.events("cut_end")) == 1, 5.0)
    ev = [(e["event"], e["direction"]) for e in relay.events() if e.get("direction")]
    assert ev == [
        ("faults", "to_gcs"),
        *[("drop", "to_gcs")] * 5,
        ("faults", "to_gcs"),
        ("cut_start", "to_vehicle"),
        ("cut_end", "to_vehicle"),
    ]
    t = {e["event"]: e["t_wall_s"] for e in relay.events()}
    assert t["cut_start"] >= 1.0 and t["cut_end"] >= 1.2
    assert [e["rules"] for e in relay.events("faults")] == [[{"drop": 1.0}], []]
    pump(relay, "v0", vehicle, [Frames(1).heartbeat()])
    assert gcs.recv()[0]  # drop rule gone


def test_plan_in_vehicle_time(relay_factory, peers):
    """Vehicle time comes from the telemetry's time_boot_ms: the test plays the vehicle and
    sets its clock, so the schedule is exact whatever the wall clock does."""
    gcs, vehicle = peers(), peers()
    plan = plan_from_data(
        {
            "clock": "vehicle",
            "events": [
                {"at_s": 5.0, "link": "v0", "cut": {"for_s": 2.0, "direction": "to_gcs"}},
                {"at_s": 9.0, "link": "v0", "faults": {"to_gcs": {"drop": 1.0}}},
            ],
        }
    )
    relay = relay_factory([gcs.port], plan=plan)
    f = Frames(1)
    times_ms = [4000, 4999, 5000, 6000, 6999, 7000, 8000, 8999, 9000, 9500]
    pump(relay, "v0", vehicle, [f.heartbeat() + f.attitude(t) for t in times_ms])
    arrived = [d for d, _ in gcs.recv_n(5)]
    assert gcs.drain() == []

    got = [m.time_boot_ms for d in arrived for m in parse(d) if m.get_type() == "ATTITUDE"]
    # 5000..6999 cut (the datagram that carries 5.0 s starts the cut); 9000 on dropped.
    assert got == [4000, 4999, 7000, 8000, 8999]
    start, end = relay.events("cut_start")[0], relay.events("cut_end")[0]
    assert (start["t_vehicle_s"], start["clock"], start["for_s"]) == (5.0, "vehicle", 2.0)
    assert (end["t_vehicle_s"], end["dropped"], end["reason"]) == (7.0, 3, "expired")
    assert relay.events("faults")[0]["t_vehicle_s"] == 9.0

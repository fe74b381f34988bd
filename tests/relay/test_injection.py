"""Every injection kind arrives at its target and parses as intended (or, on purpose, not)."""

from __future__ import annotations

from fcdapf_mav.relay.hostile import PX4_AUTO_LAND

from .helpers import Frames, parse


def _setup(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port], seed=2)
    vehicle.send(Frames(3).heartbeat(), relay.listen_address(0))  # the vehicle is system 3
    gcs.recv()
    assert relay.vehicle_sysid(0) == 3
    return relay, gcs, vehicle


def _burst(relay, peer, kind: str, count: int, **kw) -> list[tuple[bytes, tuple[str, int]]]:
    relay.inject(0, kind, count, **kw)
    return peer.recv_n(count)


def test_valid_frames_foreign_spoof_disarm(relay_factory, peers):
    relay, gcs, vehicle = _setup(relay_factory, peers)
    foreign = [parse(d) for d, _ in _burst(relay, gcs, "foreign", 20)]
    assert all(len(m) == 1 and m[0].get_type() == "HEARTBEAT" for m in foreign)
    assert all(m[0].get_srcSystem() not in (3, 255) for m in foreign)

    spoof = [parse(d)[0] for d, _ in _burst(relay, gcs, "spoof_heartbeat", 5)]
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in spoof} == {(3, 1)}
    assert {(m.custom_mode, m.autopilot, m.base_mode & 128) for m in spoof} == {
        (PX4_AUTO_LAND, 12, 128)
    }

    disarm = [parse(d)[0] for d, src in _burst(relay, vehicle, "disarm", 5, target="vehicle")]
    assert all(m.get_type() == "COMMAND_LONG" for m in disarm)
    assert {
        (m.get_srcSystem(), m.target_system, m.command, m.param1, m.param2) for m in disarm
    } == {(200, 3, 400, 0.0, 21196.0)}
    c = relay.counters()["v0"]
    assert (c.injected_to_gcs, c.injected_to_vehicle) == (25, 5)
    # Sent from sockets of their own, not through the relay's forwarding sockets.
    assert c.to_gcs.tx_datagrams == 1 and c.to_vehicle.tx_datagrams == 0


def test_random_and_truncated_do_not_parse(relay_factory, peers):
    relay, gcs, _ = _setup(relay_factory, peers)
    junk = [d for d, _ in _burst(relay, gcs, "random", 100)]
    assert all(1 <= len(d) <= 280 for d in junk)
    assert sum(len(parse(d)) for d in junk) == 0
    cut_short = [d for d, _ in _burst(relay, gcs, "truncated", 100)]
    assert all(d[0] in (0xFD, 0xFE) for d in cut_short)
    assert sum(len(parse(d)) for d in cut_short) == 0
    # A header claiming a long payload followed by (almost) nothing:
    claims = [d for d in cut_short if len(d) > 1 and d[1] >= 200 and len(d) < 40]
    assert claims
    ends = relay.events("inject_end")
    assert [(e["kind"], e["sent"], e["finished"]) for e in ends] == [
        ("random", 100, True),
        ("truncated", 100, True),
    ]


def test_many_source_ports_and_mixed(relay_factory, peers):
    relay, gcs, _ = _setup(relay_factory, peers)
    got = _burst(relay, gcs, "mixed", 2000, source_ports=1000)
    assert len({src for _, src in got}) == 1000
    end = relay.events("inject_end")[0]
    assert end["source_ports_used"] == 1000 and end["sent"] == 2000
    assert set(end["by_kind"]) == {"random", "truncated", "foreign", "spoof_heartbeat", "disarm"}
    valid = sum(1 for d, _ in got if parse(d))
    assert (
        valid
        == end["by_kind"]["foreign"] + end["by_kind"]["spoof_heartbeat"] + end["by_kind"]["disarm"]
    )


def test_toward_an_unknown_vehicle_is_skipped_and_counted(relay_factory, peers):
    gcs = peers()
    relay = relay_factory([gcs.port])
    relay.inject("v0", "disarm", 7, target="vehicle")
    assert relay.wait_for(lambda r: r.counters()["v0"].inject_no_destination == 7, 5.0)
    end = relay.wait_for(lambda r: bool(r.events("inject_end")), 5.0)
    assert end and relay.events("inject_end")[0]["skipped"] == 7


def test_rate_limited_burst_spreads_over_time(relay_factory, peers):
    relay, gcs, _ = _setup(relay_factory, peers)
    relay.inject(0, "foreign", 20, rate_hz=100.0, sysid=42)
    got = gcs.recv_n(20)
    assert {parse(d)[0].get_srcSystem() for d, _ in got} == {42}
    start, end = relay.events("inject_start")[0], relay.events("inject_end")[0]
    assert end["t_wall_s"] - start["t_wall_s"] >= 19 / 100.0  # 20 at 100 Hz: >= 0.19 s

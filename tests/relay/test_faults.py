"""Faults with a fixed seed over real sockets: exact counts, reproducible decisions, message
filters that keep the other frames packed, delay ordering and jitter."""

from __future__ import annotations

import random
import time

from fcdapf_mav.relay import Faults

from .helpers import Frames, debug_values, parse, pump

N = 300


def numbered(n: int = N, sysid: int = 1) -> list[bytes]:
    f = Frames(sysid)
    return [f.debug(i) for i in range(n)]


def run_to_gcs(relay_factory, peers, faults: Faults, seed: int, n: int = N) -> tuple:
    """Send ``n`` numbered datagrams through a relay with ``faults`` on to_gcs; return what
    arrived (DEBUG values in arrival order), the counters and the relay."""
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port], links={0: {"to_gcs": (faults,)}}, seed=seed)
    pump(relay, "v0", vehicle, numbered(n))
    c = relay.counters()["v0"].to_gcs
    got = debug_values([d for d, _ in gcs.recv_n(c.tx_datagrams)])
    assert gcs.drain() == []
    return got, relay.counters()["v0"].to_gcs, relay


def test_drop_follows_the_documented_draws_exactly(relay_factory, peers):
    got, c, relay = run_to_gcs(relay_factory, peers, Faults(drop=0.25), seed=42)
    # One draw per datagram from Random("<seed>/<link>/<direction>"): the contract in pipeline.py.
    rng = random.Random("42/v0/to_gcs")
    expected = [i for i in range(N) if not rng.random() < 0.25]
    assert got == expected
    assert c.dropped == N - len(expected) == len(relay.events("drop"))
    assert c.dropped_frames == c.dropped
    assert 40 < c.dropped < 110  # binomial(300, 0.25): mean 75, sd 7.5


def test_same_seed_same_run_other_seed_other_run(relay_factory, peers):
    a, _, _ = run_to_gcs(relay_factory, peers, Faults(drop=0.3, duplicate=0.2), seed=5)
    b, _, _ = run_to_gcs(relay_factory, peers, Faults(drop=0.3, duplicate=0.2), seed=5)
    c, _, _ = run_to_gcs(relay_factory, peers, Faults(drop=0.3, duplicate=0.2), seed=6)
    assert a == b
    assert a != c


def test_duplicate_sends_the_copy_right_after(relay_factory, peers):
    got, c, relay = run_to_gcs(relay_factory, peers, Faults(duplicate=0.2), seed=3)
    rng = random.Random("3/v0/to_gcs")
    expected = []
    for i in range(N):
        expected += [i, i] if rng.random() < 0.2 else [i]
    assert got == expected
    assert c.duplicated == len(got) - N == len(relay.events("duplicate"))
    assert c.tx_datagrams == N + c.duplicated


def test_reorder_sends_a_held_datagram_after_the_next(relay_factory, peers):
    rule = Faults(reorder=0.2, reorder_max_ms=60_000)  # only a successor releases
    rng = random.Random("9/v0/to_gcs")
    held_flags = [rng.random() < 0.2 for _ in range(N + 50)]
    n = next(i for i in range(N, N + 50) if not held_flags[i]) + 1  # the last one is not held
    got, c, _ = run_to_gcs(relay_factory, peers, rule, seed=9, n=n)
    expected, held = [], []
    for i in range(n):
        if held_flags[i]:
            held.append(i)
        else:
            expected += [i, *held]
            held = []
    assert got == expected
    assert c.reordered == sum(held_flags[:n])
    late = sum(1 for k, v in enumerate(got) if any(w > v for w in got[:k]))
    assert late == c.reordered  # each held datagram arrives after a later one


def test_corruption_breaks_exactly_the_logged_byte(relay_factory, peers):
    for where in ("payload", "header"):
        gcs, vehicle = peers(), peers()
        relay = relay_factory(
            [gcs.port], links={0: {"to_gcs": (Faults(corrupt=0.3, corrupt_where=where),)}}, seed=1
        )
        sent = numbered(200)
        pump(relay, "v0", vehicle, sent)
        received = [d for d, _ in gcs.recv_n(200)]
        events = relay.events("corrupt")
        c = relay.counters()["v0"].to_gcs
        assert c.corrupted == len(events) > 20
        bad = [k for k, (s, r) in enumerate(zip(sent, received, strict=True)) if s != r]
        assert len(bad) == c.corrupted
        for k, ev in zip(bad, events, strict=True):
            diff = [i for i in range(len(sent[k])) if sent[k][i] != received[k][i]]
            assert diff == [ev["offset"]]
            assert sent[k][ev["offset"]] ^ received[k][ev["offset"]] == ev["xor"]
            if where == "payload":
                assert ev["offset"] >= 10
            else:
                assert ev["offset"] < 10
            # never parses as what was sent (a flipped message id may read as an unknown one)
            assert debug_values([received[k]]) == []
        good = [received[k] for k in range(200) if k not in bad]
        assert len(debug_values(good)) == 200 - len(bad)


def test_drop_only_heartbeat_keeps_the_rest_packed(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    rule = Faults(drop=1.0, messages=("HEARTBEAT",))
    relay = relay_factory([gcs.port], links={0: {"to_gcs": (rule,)}})
    f = Frames(1)
    hb, att, st = f.heartbeat(), f.attitude(100), f.sys_status()
    pump(relay, "v0", vehicle, [hb + att + st, hb])
    data, _ = gcs.recv()
    assert data == att + st  # one datagram, the other frames in place
    assert relay.wait_for(lambda r: r.counters()["v0"].to_gcs.dropped == 2, 3.0)
    assert gcs.drain() == []  # the lone heartbeat left nothing to send
    drops = relay.events("drop")
    assert [(e["unit"], e["messages"]) for e in drops] == [("frame", ["HEARTBEAT"])] * 2


def test_drop_only_setpoints_toward_the_vehicle(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    rule = Faults(drop=1.0, messages=("SET_POSITION_TARGET_LOCAL_NED",))
    relay = relay_factory([gcs.port], links={0: {"to_vehicle": (rule,)}})
    vehicle.send(Frames(1).heartbeat(), relay.listen_address(0))
    gcs.recv()
    g = Frames(255)
    pump(
        relay, "v0", gcs, [g.setpoint(), g.heartbeat(), g.setpoint() + g.heartbeat()], "to_vehicle"
    )
    got = [parse(d)[0].get_type() for d, _ in vehicle.recv_n(2)]
    assert got == ["HEARTBEAT", "HEARTBEAT"]
    c = relay.counters()["v0"].to_vehicle
    assert (c.dropped, c.messages["SET_POSITION_TARGET_LOCAL_NED"]) == (2, 2)


def test_delay_keeps_order_and_is_at_least_the_delay(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port], links={0: {"to_gcs": (Faults(delay_ms=40),)}})
    t_sent = time.monotonic()
    pump(relay, "v0", vehicle, numbered(50))
    got = []
    for d, _ in gcs.recv_n(50):
        got += debug_values([d])
        if len(got) == 1:
            first_latency_s = time.monotonic() - t_sent
    assert got == list(range(50))
    assert first_latency_s >= 0.040  # a lower bound only: the relay added the delay
    assert relay.counters()["v0"].to_gcs.delayed == 50
    assert relay.pending() == 0


def test_jitter_spreads_and_reorders(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    rule = Faults(delay_ms=20, jitter_ms=20)
    relay = relay_factory([gcs.port], links={0: {"to_gcs": (rule,)}}, seed=4)
    pump(relay, "v0", vehicle, numbered(100), batch=100)
    got = debug_values([d for d, _ in gcs.recv_n(100)])
    assert sorted(got) == list(range(100))
    assert got != list(range(100))  # 100 datagrams sent within a few ms, latency 0..40 ms
    delays = [e["delay_ms"] for e in relay.events("delay")]
    assert len(delays) == 100 and min(delays) >= 0 and max(delays) <= 40
    assert max(delays) - min(delays) > 20


def test_delay_only_heartbeat_splits_it_out(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    rule = Faults(delay_ms=30, messages=("HEARTBEAT",))
    relay = relay_factory([gcs.port], links={0: {"to_gcs": (rule,)}})
    f = Frames(1)
    hb, att = f.heartbeat(), f.attitude(5)
    vehicle.send(hb + att, relay.listen_address(0))
    first, second = (d for d, _ in gcs.recv_n(2))
    assert (first, second) == (att, hb)


def test_set_faults_at_runtime_and_both_directions(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port])
    relay.set_faults("all", "both", Faults(drop=1.0))
    pump(relay, "v0", vehicle, numbered(10))
    assert relay.counters()["v0"].to_gcs.dropped == 10
    relay.set_faults(0, "to_gcs", None)
    pump(relay, "v0", vehicle, numbered(3))
    assert len(gcs.recv_n(3)) == 3
    assert [e["direction"] for e in relay.events("faults")] == ["to_gcs", "to_vehicle", "to_gcs"]

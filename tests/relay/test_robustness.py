"""The relay never falls over: hypothesis-fuzzed datagrams through the pure pipeline, and a
seeded flood of junk through real sockets with every kind of rule active."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from fcdapf_mav.relay import Faults
from fcdapf_mav.relay.counters import DirectionCounters
from fcdapf_mav.relay.frames import split
from fcdapf_mav.relay.pipeline import apply_rules

from .helpers import Frames, pump

_f = Frames(1)
FRAMES = [_f.heartbeat(), _f.attitude(123), _f.sys_status(), _f.setpoint(), _f.debug(5)]
datagrams = st.lists(
    st.one_of(st.sampled_from(FRAMES), st.binary(min_size=0, max_size=40)), max_size=8
).map(b"".join)
lossless_rules = st.lists(
    st.builds(
        Faults,
        duplicate=st.floats(0, 1),
        reorder=st.floats(0, 1),
        delay_ms=st.floats(0, 50),
        jitter_ms=st.floats(0, 50),
        messages=st.one_of(st.none(), st.just(("HEARTBEAT", "<junk>")), st.just(("ATTITUDE",))),
    ),
    max_size=3,
)


@settings(max_examples=300, deadline=None)
@given(data=datagrams, rules=lossless_rules, seed=st.integers(0, 2**32))
def test_lossless_rules_keep_every_byte_once_per_copy(data, rules, seed):
    chunks = split(data)
    units = apply_rules(data, chunks, rules, random.Random(seed), DirectionCounters(), _no_emit)
    pieces = sorted(
        ((p.chunk.start, bytes(p.data)) for u in units for p in u.pieces), key=lambda x: x[0]
    )
    assert b"".join(b for _, b in pieces) == data  # each chunk in exactly one unit
    assert all(u.copies >= 1 and u.delay_s >= 0 for u in units)


@settings(max_examples=300, deadline=None)
@given(
    data=datagrams,
    drop=st.floats(0, 1),
    corrupt=st.floats(0, 1),
    where=st.sampled_from(["payload", "header"]),
    seed=st.integers(0, 2**32),
)
def test_lossy_rules_never_raise_and_count(data, drop, corrupt, where, seed):
    c = DirectionCounters()
    rules = [
        Faults(drop=drop, messages=("HEARTBEAT",)),
        Faults(corrupt=corrupt, corrupt_where=where),
        Faults(drop=drop),
    ]
    units = apply_rules(data, split(data), rules, random.Random(seed), c, _no_emit)
    assert sum(len(p.data) for u in units for p in u.pieces) <= len(data)
    assert c.corrupted <= 1 + len(split(data))


def _no_emit(event: str, **fields: object) -> None:
    pass


def test_junk_flood_through_every_rule(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    rules = (
        Faults(drop=0.1, duplicate=0.1, reorder=0.1, corrupt=0.2, delay_ms=1, jitter_ms=1),
        Faults(corrupt=0.5, corrupt_where="header", messages=("<junk>", "<truncated>")),
        Faults(drop=0.5, messages=("HEARTBEAT",)),
    )
    relay = relay_factory([gcs.port], links={0: {"to_gcs": rules, "to_vehicle": rules}}, seed=5)
    rng = random.Random(3)
    flood = []
    for _ in range(1500):
        parts = [rng.choice(FRAMES) if rng.random() < 0.5 else rng.randbytes(rng.randint(0, 60))]
        parts += [rng.choice(FRAMES)[: rng.randint(1, 20)]] if rng.random() < 0.3 else []
        flood.append(b"".join(parts) or b"\xfd")
    pump(relay, "v0", vehicle, flood)
    pump(relay, "v0", gcs, flood, "to_vehicle")
    assert relay.wait_for(lambda r: r.pending() == 0, 5.0)
    assert relay.running
    for d in (relay.counters()["v0"].to_gcs, relay.counters()["v0"].to_vehicle):
        assert d.rx_datagrams == 1500
        assert d.internal_errors == 0
        assert d.dropped > 0 and d.corrupted > 0 and d.duplicated > 0 and d.reordered > 0

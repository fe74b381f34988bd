"""The JSONL event log: one line per fault applied, cut start/end, injection burst, with wall
and vehicle time, bracketed by relay_start and relay_stop (which carries the counters)."""

from __future__ import annotations

import json

import pytest

from fcdapf_mav.relay import Faults, LinkConfig, Relay, RelayConfig, RelayConfigError

from .helpers import Frames, Peer, pump


def test_event_log_lines(tmp_path, peers):
    gcs, vehicle = peers(), peers()
    path = tmp_path / "events.jsonl"
    link = LinkConfig(
        listen=("127.0.0.1", 0),
        gcs=("127.0.0.1", gcs.port),
        name="v1",
        to_gcs=(Faults(drop=0.5, messages=("ATTITUDE",)),),
    )
    with Relay(RelayConfig(links=(link,), seed=8, events_path=path)) as relay:
        f = Frames(1)
        pump(relay, "v1", vehicle, [f.heartbeat() + f.attitude(1000 + 10 * i) for i in range(40)])
        relay.cut("v1", direction="to_vehicle")
        relay.restore("v1")
        relay.inject("v1", "random", 10)
        assert relay.wait_for(lambda r: bool(r.events("inject_end")), 5.0)
        counters = relay.counters()["v1"]
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines[0]["event"] == "relay_start" and lines[-1]["event"] == "relay_stop"
    assert lines[0]["seed"] == 8
    assert lines[0]["links"][0]["to_gcs"] == [{"drop": 0.5, "messages": ["ATTITUDE"]}]
    for rec in lines:
        assert isinstance(rec["t_wall_s"], float) and isinstance(rec["t_unix_s"], float)
    walls = [rec["t_wall_s"] for rec in lines]
    assert walls == sorted(walls)
    drops = [r for r in lines if r["event"] == "drop"]
    assert len(drops) == counters.to_gcs.dropped > 5
    for r in drops:
        assert (r["link"], r["direction"], r["unit"], r["messages"]) == (
            "v1",
            "to_gcs",
            "frame",
            ["ATTITUDE"],
        )
        assert 1.0 <= r["t_vehicle_s"] <= 1.39  # vehicle time read from that very telemetry
    kinds = [r["event"] for r in lines]
    assert kinds.count("cut_start") == kinds.count("cut_end") == 1
    assert kinds.count("inject_start") == kinds.count("inject_end") == 1
    assert kinds.index("cut_start") < kinds.index("cut_end") < kinds.index("inject_start")
    stop = lines[-1]
    assert stop["counters"]["v1"]["to_gcs"]["dropped"] == counters.to_gcs.dropped
    assert stop["counters"]["v1"]["injected_to_gcs"] == 10


def test_unwritable_event_log_is_a_config_error(tmp_path):
    gcs = Peer()
    try:
        link = LinkConfig(listen=("127.0.0.1", 0), gcs=("127.0.0.1", gcs.port))
        relay = Relay(RelayConfig(links=(link,), events_path=tmp_path / "no" / "such" / "x.jsonl"))
        with pytest.raises(RelayConfigError, match="a writable file path"):
            relay.start()
        assert not relay.running
    finally:
        gcs.close()

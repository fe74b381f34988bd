"""Configuration and fault plans: what is accepted, and errors that name key, value and fix."""

from __future__ import annotations

import json

import pytest

from fcdapf_mav.relay import (
    Faults,
    LinkConfig,
    RelayConfig,
    RelayConfigError,
    load_plan,
    parse_link,
    plan_from_data,
)


def test_parse_link_forms():
    a = parse_link("14540:15540")
    assert (a.listen, a.gcs, a.name) == (("127.0.0.1", 14540), ("127.0.0.1", 15540), "14540")
    b = parse_link("v1=127.0.0.2:14541:localhost:15541")
    assert (b.listen, b.gcs, b.name) == (("127.0.0.2", 14541), ("127.0.0.1", 15541), "v1")
    c = parse_link("[::1]:14542:15542")
    assert (c.listen, c.gcs) == (("::1", 14542), ("127.0.0.1", 15542))
    d = parse_link("14543:[::1]:15543")
    assert d.gcs == ("::1", 15543)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("14540", "VEHICLE_PORT:GCS_PORT"),
        ("14540:15540:16540", "VEHICLE_PORT:GCS_PORT"),
        ("192.168.1.5:14540:15540", "a loopback address"),
        ("14540:example.com:15540", "a loopback address"),
        ("14540:70000", "a port in 1..65535"),
        ("14540:0", "a port in 1..65535"),
    ],
)
def test_parse_link_errors(text, expected):
    with pytest.raises(RelayConfigError, match=expected) as e:
        parse_link(text)
    assert e.value.where == "--link"


def test_config_refuses_non_loopback_and_duplicates():
    with pytest.raises(RelayConfigError, match=r"gcs = '10\.0\.0\.1': expected a loopback"):
        LinkConfig(listen=14540, gcs=("10.0.0.1", 15540))
    with pytest.raises(RelayConfigError, match="a different listen port per link"):
        RelayConfig(links=(parse_link("14540:15540"), parse_link("a=14540:15541")))
    with pytest.raises(RelayConfigError, match=r"links\[1\]\.name = '14540'"):
        RelayConfig(links=(parse_link("14540:15540"), parse_link("14540=14541:15541")))
    with pytest.raises(RelayConfigError, match="at least one link"):
        RelayConfig(links=())


@pytest.mark.parametrize(
    ("kwargs", "where", "expected"),
    [
        ({"drop": 1.5}, "drop", r"a number in \[0, 1\]"),
        ({"duplicate": -0.1}, "duplicate", r"a number in \[0, 1\]"),
        ({"delay_ms": float("nan")}, "delay_ms", "a number in"),
        ({"corrupt_where": "crc"}, "corrupt_where", "'payload' or 'header'"),
        ({"messages": ["NOPE"]}, "messages[0]", "a MAVLink message name"),
        ({"messages": []}, "messages", "a non-empty list"),
    ],
)
def test_faults_validation(kwargs, where, expected):
    with pytest.raises(RelayConfigError, match=expected) as e:
        Faults(**kwargs)
    assert e.value.where == where


PLAN = {
    "clock": "wall",
    "seed": 11,
    "links": {
        "all": {"to_gcs": {"drop": 0.1}, "to_vehicle": {"drop": 0.1}},
        14541: {"to_gcs": [{"drop": 1.0, "messages": ["HEARTBEAT"]}]},
    },
    "events": [
        {"at_s": 20, "link": 14540, "cut": {"for_s": 3}},
        {"at_s": 5, "clock": "vehicle", "cut": True},
        {"at_s": 30, "inject": {"kind": "mixed", "count": 10000, "source_ports": 1000}},
        {"at_s": 40, "faults": {"to_vehicle": {"delay_ms": 50, "jitter_ms": 10}}},
        {"at_s": 45, "restore": {"direction": "to_gcs"}},
    ],
}


def test_plan_from_yaml_and_json_files(tmp_path):
    y = tmp_path / "plan.yaml"
    y.write_text(
        "seed: 11\n"
        "links:\n"
        "  all: {to_gcs: {drop: 0.1}, to_vehicle: {drop: 0.1}}\n"
        "  14541:\n"
        "    to_gcs: [{drop: 1.0, messages: [HEARTBEAT]}]\n"
        "events:\n"
        "  - {at_s: 20, link: 14540, cut: {for_s: 3}}\n"
        "  - {at_s: 5, clock: vehicle, cut: true}\n"
        "  - {at_s: 30, inject: {kind: mixed, count: 10000, source_ports: 1000}}\n"
        "  - {at_s: 40, faults: {to_vehicle: {delay_ms: 50, jitter_ms: 10}}}\n"
        "  - {at_s: 45, restore: {direction: to_gcs}}\n"
    )
    j = tmp_path / "plan.json"
    j.write_text(json.dumps(PLAN))
    a, b = load_plan(y), load_plan(j)
    assert a == b
    assert a.seed == 11
    assert a.static_rules("14541", "to_gcs") == (
        Faults(drop=0.1),
        Faults(drop=1.0, messages=("HEARTBEAT",)),
    )
    assert [e.action for e in a.events] == ["cut", "cut", "inject", "faults", "restore"]
    cut = a.events[0]
    assert (cut.link, cut.at_s, cut.for_s, cut.direction, cut.clock) == (
        "14540",
        20.0,
        3.0,
        "both",
        "wall",
    )
    assert a.events[1].clock == "vehicle" and a.events[1].for_s is None
    assert a.events[2].inject.count == 10000 and a.events[2].inject.source_ports == 1000
    cfg = RelayConfig(links=(parse_link("14540:15540"), parse_link("14541:15541")), plan=a)
    assert cfg.effective_seed == 11
    assert RelayConfig(links=cfg.links, plan=a, seed=3).effective_seed == 3


@pytest.mark.parametrize(
    ("patch", "where", "expected"),
    [
        ({"clock": "gps"}, "plan.clock", "'wall' or 'vehicle'"),
        ({"speed": 1}, "plan.speed", "one of the keys"),
        ({"links": {"all": {"up": {}}}}, "plan.links.all.up", "one of the keys"),
        ({"links": {"all": {"to_gcs": {"drop": 2}}}}, "plan.links.all.to_gcs.drop", r"\[0, 1\]"),
        ({"links": {"all": {"to_gcs": {"lose": 0.1}}}}, "plan.links.all.to_gcs.lose", "fault keys"),
        ({"events": [{"cut": True}]}, "plan.events[0].at_s", "a time in seconds"),
        ({"events": [{"at_s": 1}]}, "plan.events[0]", "exactly one action"),
        ({"events": [{"at_s": 1, "cut": True, "restore": True}]}, "plan.events[0]", "exactly one"),
        ({"events": [{"at_s": -1, "cut": True}]}, "plan.events[0].at_s", "a time in seconds"),
        ({"events": [{"at_s": 1, "cut": {"for_s": "3"}}]}, "plan.events[0].cut.for_s", "a time"),
        (
            {"events": [{"at_s": 1, "cut": {"direction": "up"}}]},
            "plan.events[0].cut.direction",
            "'to_gcs' or 'to_vehicle' or 'both'",
        ),
        (
            {"events": [{"at_s": 1, "inject": {"kind": "nuke", "count": 1}}]},
            "plan.events[0].inject.kind",
            "one of",
        ),
        (
            {"events": [{"at_s": 1, "inject": {"kind": "random"}}]},
            "plan.events[0].inject.count",
            "required",
        ),
        (
            {"events": [{"at_s": 1, "inject": {"kind": "random", "count": 5, "rate_hz": 0}}]},
            "plan.events[0].inject.rate_hz",
            "a number > 0",
        ),
    ],
)
def test_plan_errors_name_the_key_path(patch, where, expected):
    data = {**PLAN, **patch}
    with pytest.raises(RelayConfigError, match=expected) as e:
        plan_from_data(data)
    assert e.value.where == where


def test_plan_names_unknown_links_and_bad_files(tmp_path):
    plan = plan_from_data({"events": [{"at_s": 1, "link": "14599", "cut": True}]})
    with pytest.raises(RelayConfigError, match=r"plan\.events\[0\]\.link = '14599'"):
        RelayConfig(links=(parse_link("14540:15540"),), plan=plan)
    with pytest.raises(RelayConfigError, match="an existing regular file"):
        load_plan(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("links: [\n  - {\n")
    with pytest.raises(RelayConfigError, match=r"bad\.yaml: line 2 = .*: expected valid YAML"):
        load_plan(bad)

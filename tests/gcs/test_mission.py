"""Mission validation: every broken file gets a message with key path, value, expectation; exit 2.

The scenario part is validated by the planner's loader (``planner.scenario``); these cases check
that its errors come out pointing into the mission file, and the ground station's own keys.
"""

from __future__ import annotations

import copy
import socket
from pathlib import Path
from typing import Any

import pytest
import yaml

from fcdapf_mav.gcs.cli import main as gcs_main
from fcdapf_mav.gcs.mission import MissionError, load_mission, parse_connection, parse_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _base() -> dict[str, Any]:
    return yaml.safe_load((MISSIONS / "v_formation.yaml").read_text())


def _set(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """Copy of ``doc`` with ``a.b[2].c`` set to ``value`` (``...`` deletes the key)."""
    doc = copy.deepcopy(doc)
    keys: list[Any] = []
    for part in path.split("."):
        name, *idx = part.replace("]", "").split("[")
        keys.append(name)
        keys.extend(int(i) for i in idx)
    node = doc
    for k in keys[:-1]:
        node = node[k]
    if value is ...:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return doc


EXTERNAL = [
    {"name": "green", "sysid": 1, "connection": "udpin:127.0.0.1:14540"},
    {"name": "yellow", "sysid": 2, "connection": "udpin:127.0.0.1:14541"},
    {"name": "blue", "sysid": 3, "connection": "udpin:127.0.0.1:14542"},
]

BROKEN = [
    # (case, path, value, key path in the message, words of the expectation)
    ("missing scenario", "scenario", ..., "scenario", "this key to be present"),
    ("missing map", "scenario.map", ..., "scenario.map", "required key"),
    ("unknown top key", "speed", 3, "speed", "one of the keys"),
    (
        "wrong type altitude",
        "scenario.map.altitude_m",
        "high",
        "scenario.map.altitude_m",
        "a number",
    ),
    (
        "goal off the map",
        "scenario.vehicles[1].goal_cells",
        [150, 40],
        "scenario.vehicles[1].goal_cells",
        "inside the map",
    ),
    (
        "goal inside an obstacle",
        "scenario.vehicles[1].goal_cells",
        [25, 20],
        "scenario.vehicles[1].goal_cells",
        "outside every static obstacle",
    ),
    (
        "unreachable goal",
        "scenario.obstacles.static",
        [
            {"type": "polygon", "vertices_cells": v}
            for v in (
                [[44, 34], [56, 34], [56, 36], [44, 36]],
                [[44, 44], [56, 44], [56, 46], [44, 46]],
                [[44, 34], [46, 34], [46, 46], [44, 46]],
                [[54, 34], [56, 34], [56, 46], [54, 46]],
            )
        ],
        "scenario.vehicles[1].goal_cells",
        "walled in",
    ),
    (
        "unknown algorithm",
        "scenario.algorithm.name",
        "astar",
        "scenario.algorithm.name",
        "one of fcd",
    ),
    ("duplicate sysid", "vehicles[1].sysid", 1, "vehicles[1].sysid", "not already used by green"),
    ("sysid out of range", "vehicles[0].sysid", 300, "vehicles[0].sysid", "[1, 254]"),
    ("sysid of the gcs", "gcs.sysid", 2, "gcs.sysid", "different from vehicle yellow"),
    (
        "unknown vehicle name",
        "vehicles[2].name",
        "red",
        "vehicles[2].name",
        "name of a scenario vehicle",
    ),
    (
        "bad connection scheme",
        "vehicles",
        [dict(EXTERNAL[0], connection="http://x:1"), *EXTERNAL[1:]],
        "vehicles[0].connection",
        "pymavlink connection string",
    ),
    (
        "bad port",
        "vehicles",
        [dict(EXTERNAL[0], connection="udpin:127.0.0.1:70000"), *EXTERNAL[1:]],
        "vehicles[0].connection",
        "port between 1",
    ),
    (
        "bad baud",
        "vehicles",
        [dict(EXTERNAL[0], connection="/dev/ttyUSB0,12345"), *EXTERNAL[1:]],
        "vehicles[0].connection",
        "baud rate",
    ),
    (
        "shared udpin port",
        "vehicles",
        [EXTERNAL[0], dict(EXTERNAL[1], connection=EXTERNAL[0]["connection"]), EXTERNAL[2]],
        "vehicles[1].connection",
        "not already used by green",
    ),
    (
        "half external",
        "vehicles",
        [EXTERNAL[0], {"name": "yellow"}, {"name": "blue"}],
        "vehicles",
        "either every vehicle with a connection",
    ),
    ("unknown backend", "vehicles[0].link", "grpc", "vehicles[0].link", "one of pymavlink"),
    ("slow setpoints", "rates.setpoint_hz", 5, "rates.setpoint_hz", ">= 20 Hz"),
    ("slow planning", "rates.plan_hz", 10, "rates.plan_hz", ">= 20 Hz"),
    (
        "planner period against plan_hz",
        "scenario.algorithm.params",
        {"planner_period_s": 0.1},
        "rates.plan_hz",
        "1 / scenario.algorithm.params.planner_period_s = 10 Hz",
    ),
    (
        "emulator system ids",
        "vehicles[1].sysid",
        7,
        "vehicles[1].sysid",
        "2 or none: the built-in emulator gives scenario vehicle 1 (yellow) system id 2",
    ),
    ("negative timeout", "timeouts.armable_s", -1, "timeouts.armable_s", "a number > 0"),
    ("bad failsafe", "failsafe.link_loss", "panic", "failsafe.link_loss", "one of land, hold"),
    ("bad at_end", "flight.at_end", "crash", "flight.at_end", "one of land, hold"),
    (
        "bad telemetry message",
        "rates.telemetry_hz",
        {"NOT_A_MESSAGE": 5},
        "rates.telemetry_hz.NOT_A_MESSAGE",
        "MAVLink message name",
    ),
    ("home latitude", "home.lat_deg", 123.0, "home.lat_deg", "[-90, 90]"),
]


@pytest.mark.parametrize(
    ("case", "path", "value", "key_path", "expected"), BROKEN, ids=[b[0] for b in BROKEN]
)
def test_broken_mission(
    case, path, value, key_path, expected, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
):
    doc = _set(_base(), path, value)
    with pytest.raises(MissionError) as exc:
        parse_mission(doc, "m.yaml")
    assert exc.value.key_path == key_path, str(exc.value)
    assert expected in exc.value.expected, str(exc.value)
    assert str(exc.value).startswith(f"m.yaml: {key_path} = ")
    # the CLI: one line on stderr, exit 2, nothing contacted (no socket, no run folder)
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(doc))
    opened: list[object] = []
    real = socket.socket.__init__

    def spy(self: socket.socket, *a: Any, **k: Any) -> None:
        opened.append(a)
        real(self, *a, **k)

    monkeypatch.setattr(socket.socket, "__init__", spy)
    code = gcs_main(["--mission", str(f), "--run-dir", str(tmp_path / "run")])
    monkeypatch.undo()
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and key_path in err
    assert not opened
    assert not (tmp_path / "run").exists()


def test_missing_file_and_bad_yaml(tmp_path: Path, capsys):
    assert gcs_main(["--mission", str(tmp_path / "none.yaml")]) == 2
    assert "an existing mission YAML file" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    assert gcs_main(["--mission", str(bad)]) == 2
    assert "valid YAML" in capsys.readouterr().err


@pytest.mark.parametrize(
    "name",
    [
        "v_formation.yaml",
        "v_formation_exp2.yaml",
        "v_formation_exp3.yaml",
        "v_formation_px4_sitl.yaml",
        "v_formation_ardupilot_sitl.yaml",
    ],
)
def test_shipped_missions_are_valid(name: str, capsys):
    m = load_mission(MISSIONS / name)
    assert [v.name for v in m.vehicles] == ["green", "yellow", "blue"]
    assert gcs_main(["--mission", str(MISSIONS / name), "--check"]) == 0
    assert "valid" in capsys.readouterr().out
    if "sitl" in name:
        assert not m.uses_emulator and m.home is not None
        assert [v.sysid for v in m.vehicles] == [1, 2, 3]


def test_connection_strings():
    assert parse_connection("udpin:127.0.0.1:14540").mavsdk == "udpin://127.0.0.1:14540"
    assert parse_connection("udp:127.0.0.1:14540").pymavlink == "udpin:127.0.0.1:14540"
    assert parse_connection("tcp:127.0.0.1:5760").mavsdk == "tcpout://127.0.0.1:5760"
    c = parse_connection("/dev/ttyUSB0,57600")
    assert (c.kind, c.device, c.baud, c.pymavlink) == (
        "serial",
        "/dev/ttyUSB0",
        57600,
        "/dev/ttyUSB0,57600",
    )
    assert parse_connection("/dev/ttyACM0").baud == 57600
    for bad in ("udpin:127.0.0.1", "udpin:300.0.0.1:5", "serial:/dev/x", "", 5):
        with pytest.raises(MissionError):
            parse_connection(bad)  # type: ignore[arg-type]


def test_mission_values_reach_the_links():
    m = load_mission(MISSIONS / "v_formation.yaml")
    cfg = m.link_config(1, "udpout:127.0.0.1:1", 2)
    assert (cfg.name, cfg.sysid, cfg.gcs_sysid, cfg.setpoint_hz) == ("yellow", 2, 255, 20.0)
    assert m.tolerance_m == m.scenario.metrics.tolerance_m
    ctx = m.export_context()
    assert ctx.goals_ne_m[1] == pytest.approx((50.0, 50.0))  # green's goal (50, 50) cells

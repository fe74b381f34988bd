"""The one mission format: every shipped file and every broken case through the one loader.

Missions go through ``gcs.mission`` (and ``fcdapf-gcs --mission M``: exit 2, one line, no socket,
no run folder); scenarios through ``planner.scenario`` *and* inline in a mission, where the same
error must come out with the key path prefixed ``scenario.``: one path, one message. Each case
asserts the exact key path and words of the expectation. Longer than our modules usually are on
purpose: the tables are the list of every broken case, read in one place.
"""

from __future__ import annotations

import copy
import json
import math
import socket
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.fileformat.limits import (
    MAX_FILE_BYTES,
    MAX_MOVING_OBSTACLES,
    MAX_STATIC_OBSTACLES,
    MAX_TELEMETRY_MESSAGES,
    MAX_VEHICLES,
    MAX_WAYPOINTS,
)
from fcdapf_mav.gcs.cli import main as gcs_main
from fcdapf_mav.gcs.links.endpoint import parse_connection
from fcdapf_mav.gcs.mission import MissionError, load_mission, parse_mission
from fcdapf_mav.gcs.mission_file import main as schema_main
from fcdapf_mav.gcs.mission_file import schemas
from fcdapf_mav.planner.errors import ScenarioError
from fcdapf_mav.planner.scenario import load_scenario, scenario_from_mapping

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SHIPPED = sorted(MISSIONS.glob("*.yaml"))
UNSET_ENV = "FCDAPF_TEST_UNSET_SIGNING_KEY"


def _is_mission(path: Path) -> bool:
    return "scenario" in yaml.safe_load(path.read_text())


class Edits(dict):
    """Several edits of one case: ``{path: value}``."""


def _set(doc: Any, path: str, value: Any) -> Any:
    """Copy of ``doc`` with ``a.b[2].c`` set to ``value`` (``...`` deletes the key; an
    :class:`Edits` value applies each of its own paths under ``path``)."""
    if isinstance(value, Edits):
        for sub, v in value.items():
            doc = _set(doc, f"{path}.{sub}" if path else sub, v)
        return doc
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


def _cli_rejects(doc: Any, key_path: str, tmp_path: Path, capsys, monkeypatch) -> None:
    """``fcdapf-gcs --mission`` on ``doc``: exit 2, one line naming ``key_path``, nothing
    contacted (no socket created, no run folder)."""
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
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and key_path in err, err
    assert not opened
    assert not (tmp_path / "run").exists()


# --------------------------------------------------------------------------- shipped files
@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_every_shipped_file_is_valid(path: Path, capsys) -> None:
    if _is_mission(path):
        m = load_mission(path)
        assert [v.name for v in m.vehicles] == list(m.scenario.names)
        assert gcs_main(["--mission", str(path), "--check"]) == 0
        assert f"{path}: valid" in capsys.readouterr().out
    else:
        sc = load_scenario(path)
        assert sc.name == yaml.safe_load(path.read_text())["name"]
        # the same file as a mission's scenario: the same scenario comes out
        m = parse_mission({"scenario": path.name}, "m.yaml", MISSIONS)
        assert m.scenario.names == sc.names
        assert m.scenario.goals_ne_m.tolist() == sc.goals_ne_m.tolist()


def test_the_shipped_files_are_missions_and_scenarios() -> None:
    kinds = sorted(_is_mission(p) for p in SHIPPED)
    assert kinds.count(True) == 7 and kinds.count(False) == 4, [p.name for p in SHIPPED]


_BOUNDS = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum")
_SIZES = ("minItems", "maxItems", "minLength", "maxLength", "maxProperties")


def _outline(node: Any, root: dict[str, Any]) -> Any:
    """What a schema accepts, without the ways pydantic versions spell it (``$ref`` inside an
    ``allOf``, ``0`` or ``0.0``, ``const`` or a one-value ``enum``)."""
    if not isinstance(node, dict):
        return node
    while "$ref" in node or (len(node.get("allOf", [])) == 1):
        ref = node["$ref"] if "$ref" in node else node["allOf"][0].get("$ref")
        if ref is None:
            node = node["allOf"][0]
            continue
        extra = {k: v for k, v in node.items() if k not in ("$ref", "allOf")}
        node = {**root["$defs"][ref.rsplit("/", 1)[1]], **extra}
    out: dict[str, Any] = {}
    if "type" in node:
        out["type"] = node["type"]
    if "const" in node or "enum" in node:
        out["values"] = sorted(map(str, node["enum"] if "enum" in node else [node["const"]]))
    out.update({k: float(node[k]) for k in _BOUNDS if k in node})
    out.update({k: int(node[k]) for k in _SIZES if k in node})
    out["required"] = sorted(node.get("required", []))
    for key in ("properties",):
        if key in node:
            out[key] = {k: _outline(v, root) for k, v in node[key].items()}
    for key in ("items", "additionalProperties"):
        if isinstance(node.get(key), dict):
            out[key] = _outline(node[key], root)
    for key in ("prefixItems", "anyOf", "oneOf"):
        if key in node:
            out[key] = sorted((_outline(v, root) for v in node[key]), key=repr)
    return out


def test_schema_files_are_generated_from_the_models(tmp_path: Path) -> None:
    """The shipped schemas say what the models accept (exactly as written when the same pydantic
    wrote them: ``python -m fcdapf_mav.gcs.mission_file --write missions/schema``)."""
    for name, schema in schemas().items():
        shipped = json.loads((MISSIONS / "schema" / name).read_text())
        assert _outline(shipped, shipped) == _outline(schema, schema), f"{name}: regenerate it"
    if all(
        json.loads((MISSIONS / "schema" / n).read_text())["$comment"] == s["$comment"]
        for n, s in schemas().items()
    ):
        assert schema_main(["--check", str(MISSIONS / "schema")]) == 0
    assert schema_main(["--check", str(tmp_path)]) == 1  # a missing file is stale too


# --------------------------------------------------------------------------- scenario cases
SCENARIO_BASE = yaml.safe_load((MISSIONS / "exp1_static.yaml").read_text())
# vehicles: [0] yellow follower (10, 10) -> (50, 40), [1] blue follower (95, 10) -> (70, 40),
# [2] green leader (25, 95) -> (50, 50); obstacles: circles at (25, 20) and (80, 20), radius 6.
WALLS = [
    {"type": "polygon", "vertices_cells": v}
    for v in (
        [[44, 34], [56, 34], [56, 36], [44, 36]],
        [[44, 44], [56, 44], [56, 46], [44, 46]],
        [[44, 34], [46, 34], [46, 46], [44, 46]],
        [[54, 34], [56, 34], [56, 46], [54, 46]],
    )
]
V = {"type": "v", "spacing_cells": 10, "heading_deg": 0, "half_angle_deg": 45}
FOLLOWER = {"name": "f", "role": "follower", "start_cells": [1, 1]}
CIRCLE = {"type": "circle", "centre_cells": [5, 5], "radius_cells": 1}
MOVER = {"waypoints_cells": [[50, 90]], "speed_m_s": 1, "radius_cells": 1}


def _many_vehicles(n: int) -> list[dict[str, Any]]:
    return [dict(FOLLOWER, name=f"v{i}") for i in range(n)]


SCENARIO_CASES: list[tuple[str, str, Any, str, str]] = [
    # (case, path, value (... deletes), key path, words of the expectation)
    (
        "goal in obstacle",
        "vehicles[0].goal_cells",
        [26, 21],
        "vehicles[0].goal_cells",
        "outside every static",
    ),
    (
        "start off map",
        "vehicles[1].start_cells",
        [101, 50],
        "vehicles[1].start_cells",
        "inside the map",
    ),
    ("start nan", "vehicles[0].start_cells", [math.nan, 3], "vehicles[0].start_cells[0]", "finite"),
    (
        "start a string",
        "vehicles[0].start_cells",
        "10,10",
        "vehicles[0].start_cells",
        "a list of 2 items",
    ),
    (
        "start one number",
        "vehicles[0].start_cells",
        [10],
        "vehicles[0].start_cells",
        "a list of 2 items",
    ),
    ("cell size negative", "map.m_per_cell", -1.0, "map.m_per_cell", "a finite number > 0"),
    ("vehicle name missing", "vehicles[0].name", ..., "vehicles[0].name", "required key"),
    ("name missing", "name", ..., "name", "required key"),
    ("map missing", "map", ..., "map", "required key"),
    ("map size missing", "map.size_cells", ..., "map.size_cells", "required key"),
    ("unknown map key", "map.sise", 3, "map.sise", "no such key (allowed: size_cells"),
    ("unknown top key", "speed", 3, "speed", "no such key"),
    ("two leaders", "vehicles[0].role", "leader", "vehicles[*].role", "exactly one 'leader'"),
    ("no leader", "vehicles[2].role", "follower", "vehicles[*].role", "exactly one 'leader'"),
    ("unknown role", "vehicles[0].role", "wingman", "vehicles[0].role", "one of leader, follower"),
    (
        "radius a string",
        "obstacles.static[0].radius_cells",
        "big",
        "obstacles.static[0].radius_cells",
        "a finite number > 0",
    ),
    (
        "circle keys on a polygon",
        "obstacles.static[0].type",
        "polygon",
        "obstacles.static[0].vertices_cells",
        "required key",
    ),
    (
        "unknown obstacle type",
        "obstacles.static[0].type",
        "cone",
        "obstacles.static[0].type",
        "one of circle, polygon",
    ),
    (
        "obstacle type missing",
        "obstacles.static[0].type",
        ...,
        "obstacles.static[0].type",
        "one of circle, polygon (required key)",
    ),
    (
        "non-convex polygon",
        "obstacles.static",
        [{"type": "polygon", "vertices_cells": [[0, 0], [10, 0], [2, 2], [0, 10]]}],
        "obstacles.static[0].vertices_cells",
        "convex",
    ),
    (
        "obstacle off the map",
        "obstacles.static[0].centre_cells",
        [-9, 20],
        "obstacles.static[0].centre_cells",
        "overlapping the map [0, 100] x [0, 100] cells",
    ),
    (
        "waypoint off the map",
        "obstacles.moving",
        [dict(MOVER, waypoints_cells=[[50, 90], [50, 120]])],
        "obstacles.moving[0].waypoints_cells[1]",
        "inside the map",
    ),
    (
        "no waypoint",
        "obstacles.moving",
        [dict(MOVER, waypoints_cells=[])],
        "obstacles.moving[0].waypoints_cells",
        "1 to 1000 items",
    ),
    ("unknown algorithm", "algorithm.name", "astar", "algorithm.name", "one of fcd, "),
    (
        "zero cruise speed",
        "algorithm.params",
        {"cruise_speed_m_s": 0.0},
        "algorithm.params.cruise_speed_m_s",
        "> 0",
    ),
    (
        "unknown parameter",
        "algorithm.params",
        {"k_attraction": 1.0},
        "algorithm.params.k_attraction",
        "no such key (allowed: k_att",
    ),
    (
        "fractional neighbours",
        "algorithm.params",
        {"max_neighbours": 2.5},
        "algorithm.params.max_neighbours",
        "an integer",
    ),
    (
        "nan parameter",
        "algorithm.params",
        {"k_att": math.nan},
        "algorithm.params.k_att",
        "a finite number >= 0",
    ),
    (
        "goals too close",
        "vehicles[1].goal_cells",
        [51, 40],
        "vehicles[1] goal",
        "min_separation_m = 2.0 m from the goal of vehicles[0]",
    ),
    (
        "starts too close",
        "vehicles[1].start_cells",
        [10.5, 10],
        "vehicles[1].start_cells",
        "at least 1.0 m from vehicles[0]",
    ),
    (
        "duplicate name",
        "vehicles[1].name",
        "yellow",
        "vehicles[1].name",
        "a name not used by another vehicle",
    ),
    (
        "explicit without a goal",
        "vehicles[1].goal_cells",
        ...,
        "vehicles[1].goal_cells",
        "a goal for every vehicle",
    ),
    (
        "sim step not a divisor",
        "sim.dt_s",
        0.03,
        "sim.dt_s",
        "a divisor of algorithm.params.planner_period_s = 0.1 s",
    ),
    ("unreachable goal", "obstacles.static", WALLS, "vehicles[0].goal_cells", "walled in"),
    (
        "V slot off the map",
        "formation",
        dict(V, spacing_cells=200),
        "formation",
        "every V slot inside the map",
    ),
    (
        "V slot in an obstacle",
        "",
        Edits(
            {
                "formation": V,
                "obstacles.static": [dict(CIRCLE, centre_cells=[42.9, 42.9])],
                "vehicles[0].goal_cells": ...,
                "vehicles[1].goal_cells": ...,
            }
        ),
        "formation",
        "every V slot outside the inflated obstacles",
    ),
    (
        "V leader without goal",
        "",
        Edits({"formation": V, "vehicles[2].goal_cells": ...}),
        "vehicles[2].goal_cells",
        "the leader's goal (the tip of the V)",
    ),
    (
        "V both angle pairs",
        "formation",
        dict(V, theta1_deg=200),
        "formation.heading_deg",
        "either heading_deg + half_angle_deg or theta1_deg + theta2_deg",
    ),
    (
        "V one theta",
        "formation",
        {"type": "v", "spacing_cells": 10, "theta1_deg": 200},
        "formation.theta2_deg",
        "both theta1_deg and theta2_deg",
    ),
    (
        "V no opening",
        "formation",
        {"type": "v", "spacing_cells": 10},
        "formation.half_angle_deg",
        "the V's half opening",
    ),
    (
        "V opening too wide",
        "formation",
        dict(V, half_angle_deg=95),
        "formation.half_angle_deg",
        "> 0 and <= 90",
    ),
    (
        "V spacing missing",
        "formation",
        {"type": "v", "half_angle_deg": 45},
        "formation.spacing_cells",
        "required key",
    ),
    ("unknown formation", "formation", {"type": "w"}, "formation.type", "one of explicit, v"),
    (
        "V key on explicit",
        "formation",
        {"spacing_cells": 3},
        "formation.spacing_cells",
        "no such key (allowed: type)",
    ),
    ("metrics not a mapping", "metrics", [1], "metrics", "a mapping with the keys tolerance_m"),
    ("zero tolerance", "metrics.tolerance_m", 0, "metrics.tolerance_m", "a finite number > 0"),
    ("negative k_att", "vehicles[0].k_att", -1, "vehicles[0].k_att", ">= 0"),
    ("bool for a number", "map.altitude_m", True, "map.altitude_m", "a finite number > 0"),
    (
        "sensor range nan",
        "map.sensor_range_m",
        math.nan,
        "map.sensor_range_m",
        "a number > 0 or .inf",
    ),
    ("description a number", "description", 5, "description", "a string"),
    ("stall stop zero", "sim.stall_stop_s", 0, "sim.stall_stop_s", "a number > 0 or .inf"),
    # bounds on what a file can make the ground station allocate
    (
        "coordinate overflowing metres",
        "obstacles.static[0].centre_cells",
        [1e308, 20],
        "obstacles.static[0].centre_cells[0]",
        "a finite number in [-1e+06, 1e+06]",
    ),
    (
        "radius overflowing cell indices",
        "map.safety_radius_m",
        1e300,
        "map.safety_radius_m",
        "a finite number in [0, 1e+06]",
    ),
    ("cells too large", "map.m_per_cell", 1e308, "map.m_per_cell", "> 0 and <= 1000"),
    ("map too big", "map.size_cells", [2001, 100], "map.size_cells[0]", "an integer in [2, 2000]"),
    ("map side a float", "map.size_cells", [100.0, 100], "map.size_cells[0]", "an integer"),
    ("map side tiny", "map.size_cells", [1, 100], "map.size_cells[0]", "an integer in [2, 2000]"),
    ("no vehicle", "vehicles", [], "vehicles", "a list of 1 to 1000 items"),
    (
        "too many vehicles",
        "vehicles",
        _many_vehicles(MAX_VEHICLES + 1),
        "vehicles",
        "a list of 1 to 1000 items (bounded by MAX_VEHICLES)",
    ),
    (
        "too many obstacles",
        "obstacles.static",
        [CIRCLE] * (MAX_STATIC_OBSTACLES + 1),
        "obstacles.static",
        "at most 1000 items (bounded by MAX_STATIC_OBSTACLES)",
    ),
    (
        "too many vertices",
        "obstacles.static",
        [{"type": "polygon", "vertices_cells": [[0, 0]] * 65}],
        "obstacles.static[0].vertices_cells",
        "3 to 64 items",
    ),
    (
        "too many movers",
        "obstacles.moving",
        [MOVER] * (MAX_MOVING_OBSTACLES + 1),
        "obstacles.moving",
        "at most 100 items (bounded by MAX_MOVING_OBSTACLES)",
    ),
    (
        "too many waypoints",
        "obstacles.moving",
        [dict(MOVER, waypoints_cells=[[50, 90]] * (MAX_WAYPOINTS + 1))],
        "obstacles.moving[0].waypoints_cells",
        "1 to 1000 items",
    ),
    ("name too long", "name", "x" * 65, "name", "at most 64 characters"),
    (
        "vehicle name too long",
        "vehicles[0].name",
        "y" * 65,
        "vehicles[0].name",
        "at most 64 characters",
    ),
    ("description too long", "description", "d" * 5000, "description", "at most 4096 characters"),
    ("simulation too long", "sim.t_max_s", 1e9, "sim.t_max_s", "within MAX_SIM_VEHICLE_STEPS"),
]


@pytest.mark.parametrize(
    ("case", "path", "value", "key_path", "expected"),
    SCENARIO_CASES,
    ids=[c[0] for c in SCENARIO_CASES],
)
def test_broken_scenario(case, path, value, key_path, expected) -> None:
    doc = _set(SCENARIO_BASE, path, value)
    with pytest.raises(ScenarioError) as info:
        scenario_from_mapping(doc, source="s.yaml")
    err = info.value
    assert err.key_path == key_path, str(err)
    assert expected in err.expected, str(err)
    assert str(err).startswith(f"s.yaml: {key_path} = ")
    # the same scenario inline in a mission: the same error, pointing into the mission
    with pytest.raises(MissionError) as minfo:
        parse_mission({"scenario": doc}, "m.yaml")
    assert minfo.value.key_path == f"scenario.{key_path}", str(minfo.value)
    assert minfo.value.expected == err.expected


def test_a_broken_scenario_file_is_named_from_the_mission(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(_set(SCENARIO_BASE, "map.size_cells", [1, 2])))
    with pytest.raises(MissionError) as info:
        parse_mission({"scenario": "s.yaml"}, "m.yaml", tmp_path)
    assert info.value.key_path == f"scenario ({tmp_path / 's.yaml'}): map.size_cells[0]"
    assert info.value.expected == "an integer in [2, 2000]"


# --------------------------------------------------------------------------- mission cases
MISSION_BASE = yaml.safe_load((MISSIONS / "v_formation.yaml").read_text())
# vehicles: [0] green (leader), [1] yellow, [2] blue, sysids 1-3, built-in emulator.
EXTERNAL = [
    {"name": "green", "sysid": 1, "connection": "udpin:127.0.0.1:14540"},
    {"name": "yellow", "sysid": 2, "connection": "udpin:127.0.0.1:14541"},
    {"name": "blue", "sysid": 3, "connection": "udpin:127.0.0.1:14542"},
]


MESSAGE_NAMES = sorted(n[15:] for n in dir(mavlink2) if n.startswith("MAVLINK_MSG_ID_"))


def _ext(k: int, **changes: Any) -> list[dict[str, Any]]:
    """The external vehicles with vehicle ``k`` changed."""
    out = copy.deepcopy(EXTERNAL)
    out[k].update(changes)
    return out


MISSION_CASES: list[tuple[str, str, Any, str, str]] = [
    ("missing scenario", "scenario", ..., "scenario", "required key"),
    ("scenario a number", "scenario", 5, "scenario", "the path of a planner scenario file"),
    (
        "scenario file missing",
        "scenario",
        "nope.yaml",
        "scenario",
        "the path of a planner scenario file",
    ),
    ("missing map", "scenario.map", ..., "scenario.map", "required key"),
    ("unknown top key", "speed", 3, "speed", "no such key (allowed: name, scenario"),
    (
        "wrong type altitude",
        "scenario.map.altitude_m",
        "high",
        "scenario.map.altitude_m",
        "a finite number > 0",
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
        WALLS,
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
    ("sysid out of range", "vehicles[0].sysid", 300, "vehicles[0].sysid", "an integer in [1, 254]"),
    ("sysid a string", "vehicles[0].sysid", "1", "vehicles[0].sysid", "an integer in [1, 254]"),
    ("sysid of the gcs", "gcs.sysid", 2, "gcs.sysid", "different from vehicle yellow"),
    ("gcs compid", "gcs.compid", 256, "gcs.compid", "an integer in [0, 255]"),
    (
        "unknown vehicle name",
        "vehicles[2].name",
        "red",
        "vehicles[2].name",
        "name of a scenario vehicle (green, yellow, blue)",
    ),
    (
        "vehicle named twice",
        "vehicles[2].name",
        "green",
        "vehicles[2].name",
        "each vehicle named once",
    ),
    (
        "role against the scenario",
        "vehicles[1].role",
        "leader",
        "vehicles[1].role",
        "follower, yellow's scenario role",
    ),
    (
        "unknown vehicle key",
        "vehicles[0].port",
        1,
        "vehicles[0].port",
        "no such key (allowed: name, connection",
    ),
    ("vehicles not a list", "vehicles", {"name": "green"}, "vehicles", "a list"),
    (
        "too many vehicles",
        "vehicles",
        [{"name": "green"}] * (MAX_VEHICLES + 1),
        "vehicles",
        "at most 1000 items (bounded by MAX_VEHICLES)",
    ),
    (
        "bad connection scheme",
        "vehicles",
        _ext(0, connection="http://x:1"),
        "vehicles[0].connection",
        "a pymavlink connection string",
    ),
    (
        "bad port",
        "vehicles",
        _ext(0, connection="udpin:127.0.0.1:70000"),
        "vehicles[0].connection",
        "a port between 1 and 65535",
    ),
    (
        "bad baud",
        "vehicles",
        _ext(0, connection="/dev/ttyUSB0,12345"),
        "vehicles[0].connection",
        "a baud rate in",
    ),
    (
        "connection a number",
        "vehicles",
        _ext(0, connection=14540),
        "vehicles[0].connection",
        "a pymavlink connection string",
    ),
    (
        "connection too long",
        "vehicles",
        _ext(0, connection="udpin:" + "h" * 5000 + ":1"),
        "vehicles[0].connection",
        "at most 4096 characters",
    ),
    (
        "shared udpin port",
        "vehicles",
        _ext(1, connection=EXTERNAL[0]["connection"]),
        "vehicles[1].connection",
        "an endpoint not already used by green",
    ),
    (
        "half external",
        "vehicles",
        [EXTERNAL[0], {"name": "yellow"}, {"name": "blue"}],
        "vehicles",
        "either every vehicle with a connection",
    ),
    ("unknown backend", "vehicles[0].link", "grpc", "vehicles[0].link", "one of pymavlink, mavsdk"),
    (
        "mavsdk on ardupilot",
        "autopilot",
        "ardupilot",
        "vehicles[0].link",
        "pymavlink for ArduPilot",
    ),
    ("unknown autopilot", "autopilot", "apm", "autopilot", "one of auto, px4, ardupilot"),
    (
        "slow setpoints",
        "rates.setpoint_hz",
        5,
        "rates.setpoint_hz",
        "a finite number in [20, 200] (Hz",
    ),
    ("slow planning", "rates.plan_hz", 10, "rates.plan_hz", "a finite number in [20, 200] (Hz"),
    ("fast heartbeat", "rates.heartbeat_hz", 100, "rates.heartbeat_hz", "in [0.2, 10]"),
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
    ("negative timeout", "timeouts.armable_s", -1, "timeouts.armable_s", "a finite number > 0"),
    (
        "no retries",
        "timeouts.command_retries",
        0,
        "timeouts.command_retries",
        "an integer in [1, 100]",
    ),
    (
        "unknown timeout",
        "timeouts.boot_s",
        1,
        "timeouts.boot_s",
        "no such key (allowed: heartbeat_s",
    ),
    (
        "bad failsafe",
        "failsafe.link_loss",
        "panic",
        "failsafe.link_loss",
        "one of land, hold, continue",
    ),
    (
        "bad vehicle fault",
        "failsafe.vehicle_fault",
        "ignore",
        "failsafe.vehicle_fault",
        "one of land, hold, continue",
    ),
    ("continue for all", "failsafe.refusal", "continue", "failsafe.refusal", "one of land, hold"),
    ("negative beyond-map", "failsafe.beyond_map_m", -1, "failsafe.beyond_map_m", ">= 0"),
    ("bad at_end", "flight.at_end", "crash", "flight.at_end", "one of land, hold"),
    ("negative hold", "flight.hold_s", -1, "flight.hold_s", ">= 0"),
    (
        "zero tolerance",
        "tolerances",
        {"formation_m": 0},
        "tolerances.formation_m",
        "a finite number > 0",
    ),
    (
        "bad telemetry message",
        "rates.telemetry_hz",
        {"NOT_A_MESSAGE": 5},
        "rates.telemetry_hz.NOT_A_MESSAGE",
        "MAVLink message name",
    ),
    (
        "telemetry too fast",
        "rates.telemetry_hz",
        {"ATTITUDE": 600},
        "rates.telemetry_hz.ATTITUDE",
        "in [0, 500]",
    ),
    (
        "telemetry not a number",
        "rates.telemetry_hz",
        {"ATTITUDE": "fast"},
        "rates.telemetry_hz.ATTITUDE",
        "a finite number",
    ),
    (
        "too many telemetry entries",
        "rates.telemetry_hz",
        dict.fromkeys(MESSAGE_NAMES[: MAX_TELEMETRY_MESSAGES + 1], 1),
        "rates.telemetry_hz",
        "at most 64 entries",
    ),
    ("home latitude", "home.lat_deg", 123.0, "home.lat_deg", "> -90 and < 90"),
    ("home at a pole", "home.lat_deg", 90, "home.lat_deg", "> -90 and < 90 (not a pole)"),
    ("home without longitude", "home.lon_deg", ..., "home.lon_deg", "required key"),
    ("home too high", "home.alt_m", 20000, "home.alt_m", "in [-1000, 10000]"),
    (
        "signing with both",
        "signing",
        {"key_file": "k", "key_env": UNSET_ENV},
        "signing",
        "exactly one of key_file",
    ),
    ("signing with neither", "signing", {"link_id": 1}, "signing", "exactly one of key_file"),
    (
        "signing link id",
        "signing",
        {"key_env": UNSET_ENV, "link_id": 300},
        "signing.link_id",
        "an integer in [0, 255]",
    ),
    (
        "signing variable unset",
        "signing",
        {"key_env": UNSET_ENV},
        "signing.key_env",
        "a variable set in the environment",
    ),
    (
        "signing file missing",
        "signing",
        {"key_file": "no-such-key"},
        "signing.key_file",
        "a readable key file",
    ),
    (
        "signing file endless",
        "signing",
        {"key_file": "/dev/zero"},
        "signing.key_file",
        "a regular file of at most 4096 bytes",
    ),
    (
        "vehicle signing unset",
        "vehicles[2].signing",
        {"key_env": UNSET_ENV},
        "vehicles[2].signing.key_env",
        "a variable set",
    ),
    ("traffic without connection", "traffic", {}, "traffic.connection", "required key"),
    (
        "traffic bad connection",
        "traffic",
        {"connection": "adsb"},
        "traffic.connection",
        "a pymavlink connection string",
    ),
    (
        "emulator flavour",
        "emulator.autopilot",
        "apm",
        "emulator.autopilot",
        "one of px4, ardupilot",
    ),
    ("empty log dir", "log.dir", "", "log.dir", "a non-empty string"),
    ("mission name too long", "name", "m" * 65, "name", "at most 64 characters"),
    ("section not a mapping", "flight", "land", "flight", "a mapping with the keys at_end, hold_s"),
]


def _mission_doc(case: str, path: str, value: Any) -> Any:
    doc = _set(MISSION_BASE, path, value)
    if case == "mavsdk on ardupilot":
        doc["vehicles"][0]["link"] = "mavsdk"
    return doc


@pytest.mark.parametrize(
    ("case", "path", "value", "key_path", "expected"),
    MISSION_CASES,
    ids=[c[0] for c in MISSION_CASES],
)
def test_broken_mission(
    case, path, value, key_path, expected, tmp_path: Path, capsys, monkeypatch
) -> None:
    monkeypatch.delenv(UNSET_ENV, raising=False)
    doc = _mission_doc(case, path, value)
    with pytest.raises(MissionError) as exc:
        parse_mission(doc, "m.yaml", tmp_path)
    assert exc.value.key_path == key_path, str(exc.value)
    assert expected in exc.value.expected, str(exc.value)
    assert str(exc.value).startswith(f"m.yaml: {key_path} = ")
    _cli_rejects(doc, key_path, tmp_path, capsys, monkeypatch)


def test_traffic_endpoint_shared_with_a_vehicle() -> None:
    doc = dict(MISSION_BASE, vehicles=EXTERNAL, traffic={"connection": EXTERNAL[1]["connection"]})
    with pytest.raises(MissionError) as exc:
        parse_mission(doc, "m.yaml")
    assert exc.value.key_path == "traffic.connection"
    assert exc.value.expected == "an endpoint not used by vehicle yellow"


# --------------------------------------------------------------------------- broken files
ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 10)}]\n" for i in range(6)
)
FILE_CASES: list[tuple[str, Callable[[Path], Path], str, str]] = [
    # (case, make the file in tmp, key path, words of the expectation)
    ("missing", lambda d: d / "none.yaml", "<file>", "an existing"),
    ("a folder", lambda d: d, "<file>", "an existing"),
    ("a device", lambda d: Path("/dev/zero"), "<file>", "an existing"),
    (
        "too large",
        lambda d: _write(d, "name: x\n" + "#" * MAX_FILE_BYTES),
        "<file>",
        "at most 4194304 bytes (MAX_FILE_BYTES)",
    ),
    ("not UTF-8", lambda d: _write(d, b"name: \xff\n"), "<file>", "UTF-8 text"),
    ("not YAML", lambda d: _write(d, "name: [unclosed\n"), "line 2", "valid YAML"),
    (
        "two documents",
        lambda d: _write(d, "name: a\n---\nname: b\n"),
        "line 2",
        "valid YAML (one document)",
    ),
    (
        "alias bomb",
        lambda d: _write(d, ALIAS_BOMB),
        "line 1",
        "at most 1000000 values with aliases expanded (MAX_YAML_NODES)",
    ),
    ("recursive alias", lambda d: _write(d, "a: &a [*a]\n"), "line 1", "no recursive aliases"),
    (
        "nested too deep",
        lambda d: _write(d, "a: " + "[" * 2000 + "]" * 2000 + "\n"),
        "<document>",
        "nested at most",
    ),
    ("empty", lambda d: _write(d, ""), "<document>", "a mapping with the keys"),
    ("a list", lambda d: _write(d, "- name: x\n"), "<document>", "a mapping with the keys"),
]


def _write(folder: Path, content: str | bytes) -> Path:
    path = folder / "f.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


@pytest.mark.parametrize(
    ("case", "make", "key_path", "expected"), FILE_CASES, ids=[c[0] for c in FILE_CASES]
)
def test_broken_file(case, make, key_path, expected, tmp_path: Path, capsys) -> None:
    path = make(tmp_path)
    with pytest.raises(MissionError) as m_exc:
        load_mission(path)
    with pytest.raises(ScenarioError) as s_exc:
        load_scenario(path)
    for err in (m_exc.value, s_exc.value):
        assert err.key_path == key_path, str(err)
        assert expected in err.expected, str(err)
        assert err.source == str(path)
    assert gcs_main(["--mission", str(path), "--check"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


# --------------------------------------------------------------------------- what keeps working
def test_the_current_keys_keep_working(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("FCDAPF_TEST_SIGNING_KEY", "a passphrase")
    (tmp_path / "blue.key").write_text("another passphrase\n")
    doc = dict(
        MISSION_BASE,
        vehicles=_ext(2, signing={"key_file": "blue.key", "link_id": 7}),
        failsafe={"link_loss": "continue", "vehicle_fault": "continue", "beyond_map_m": 12},
        signing={"key_env": "FCDAPF_TEST_SIGNING_KEY", "link_id": 3},
        traffic={"connection": "udpin:127.0.0.1:14600"},
        rates={"telemetry_hz": {"ATTITUDE": 5}},
        tolerances={"dwell_s": 2.5},
    )
    m = parse_mission(doc, str(tmp_path / "m.yaml"), tmp_path)
    assert (m.failsafe.link_loss, m.failsafe.vehicle_fault, m.failsafe.beyond_map_m) == (
        "continue",
        "continue",
        12.0,
    )
    assert m.failsafe.refusal == "land" and m.timeouts.link_loss_s == 3.0
    assert m.traffic == parse_connection("udpin:127.0.0.1:14600")
    s0, s2 = m.signing_of(0), m.signing_of(2)
    assert s0 is not None and s2 is not None
    assert (s0.link_id, s2.link_id) == (3, 7) and s0.key != s2.key
    assert "FCDAPF_TEST_SIGNING_KEY" in s0.source and "blue.key" in s2.source
    assert not m.uses_emulator and m.vehicles[2].connection == parse_connection(
        "udpin:127.0.0.1:14542"
    )
    assert m.rates.telemetry_hz["ATTITUDE"] == 5.0
    assert m.rates.telemetry_hz["LOCAL_POSITION_NED"] == 50.0  # the defaults stay
    assert (m.tolerance_m, m.dwell_s) == (1.0, 2.5)
    assert m.name == "v_formation_exp1" and m.home is not None and m.home.alt_m == 488.0
    cfg = m.link_config(2, "udpin:127.0.0.1:14542", 3)
    assert cfg.signing == s2 and cfg.telemetry_hz == m.rates.telemetry_hz
    # the planner ticks at the planning rate; the simulator step divides it
    assert m.scenario.params.planner_period_s == pytest.approx(0.05)
    assert m.scenario.sim.dt_s == pytest.approx(0.01)


def test_limits_allow_the_planned_fleets() -> None:
    """The limits leave room for 100 vehicles on the emulator and a V of 10 followers a side."""
    vehicles = [
        {
            "name": f"v{i:03d}",
            "role": "leader" if i == 0 else "follower",
            "start_cells": [10 + 4 * (i % 10), 10 + 4 * (i // 10)],
            "goal_cells": [110 + 4 * (i % 10), 110 + 4 * (i // 10)],
        }
        for i in range(100)
    ]
    scenario = {"name": "hundred", "map": {"size_cells": [200, 200]}, "vehicles": vehicles}
    m = parse_mission({"scenario": scenario}, "m.yaml")
    assert len(m.vehicles) == 100 and m.uses_emulator
    assert m.vehicles[99].name == "v099"
    v_vehicles = [dict(v, goal_cells=None) for v in vehicles[:21]]
    v_vehicles[0]["goal_cells"] = [100, 150]
    v_doc = {
        "name": "v21",
        "map": {"size_cells": [200, 200]},
        "vehicles": [{k: x for k, x in v.items() if x is not None} for v in v_vehicles],
        "formation": {"type": "v", "spacing_cells": 5, "heading_deg": 0, "half_angle_deg": 45},
    }
    sc = scenario_from_mapping(v_doc)
    assert sc.n == 21 and sc.formation.kind == "v"

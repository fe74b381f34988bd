"""Scenario YAML: the missions load, paper cells become NED, V slots are assigned.

Every shipped file and every broken case run through the loader in ``tests/test_mission_format.py``.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from fcdapf_mav.planner.errors import ScenarioError
from fcdapf_mav.planner.scenario import load_scenario, scenario_from_mapping

BASE = {
    "name": "t",
    "map": {"size_cells": [100, 100], "m_per_cell": 1.0, "safety_radius_m": 1.5},
    "obstacles": {"static": [{"type": "circle", "centre_cells": [25, 20], "radius_cells": 6}]},
    "vehicles": [
        {"name": "yellow", "role": "follower", "start_cells": [10, 10], "goal_cells": [50, 40]},
        {"name": "green", "role": "leader", "start_cells": [25, 95], "goal_cells": [50, 50]},
    ],
}


def _doc(**changes) -> dict:
    doc = copy.deepcopy(BASE)
    for path, value in changes.items():
        node = doc
        keys = path.split("__")
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node[key]
        last = keys[-1]
        if value is _DELETE:
            del node[int(last) if last.isdigit() else last]
        elif last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value
    return doc


_DELETE = object()


@pytest.mark.parametrize("name", ["exp1_static", "exp2_static4", "exp3_moving", "trap_u"])
def test_mission_files_load(missions_dir: Path, name: str) -> None:
    sc = load_scenario(missions_dir / f"{name}.yaml")
    assert sc.name == name
    assert sc.world.grid.shape == (100, 100)
    assert sc.world.grid.cell_m == 1.0
    assert sc.vehicles[sc.leader_index].role == "leader"


def test_paper_coordinates_become_ned(missions_dir: Path) -> None:
    sc = load_scenario(missions_dir / "exp1_static.yaml")
    # Paper (x, y) = (25, 20) -> NED north 20, east 25.
    np.testing.assert_allclose(sc.world.static.circle_centres_ne_m[0], [20.0, 25.0])
    np.testing.assert_allclose(sc.starts_ne_m[sc.names.index("blue")], [10.0, 95.0])
    np.testing.assert_allclose(sc.goals_ne_m[sc.names.index("green")], [50.0, 50.0])
    sc3 = load_scenario(missions_dir / "exp3_moving.yaml")
    goals = sc3.frame.from_ne(sc3.goals_ne_m)
    np.testing.assert_allclose(goals[sc3.names.index("yellow")], [50.0, 50.0], atol=1e-9)
    np.testing.assert_allclose(goals[sc3.names.index("blue")], [70.0, 50.0], atol=1e-9)
    mo = sc3.world.moving.obstacles[0]
    assert mo.speed_m_s == 2.5 and mo.radius_m == 3.0
    assert mo.finish_time_s == pytest.approx(32.0)


def test_nan_and_inf_from_yaml(tmp_path: Path) -> None:
    doc = _doc()
    text = yaml.safe_dump(doc).replace("- 50\n  - 40", "- .nan\n  - 40")
    path = tmp_path / "nan.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"goal_cells\[0\] = nan: expected a finite number"):
        load_scenario(path)
    path.write_text(yaml.safe_dump(doc) + "sim: {stall_stop_s: .inf, t_max_s: .inf}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert (info.value.key_path, info.value.value) == ("sim.t_max_s", math.inf)
    path.write_text(yaml.safe_dump(doc) + "sim: {stall_stop_s: .inf}\n")
    assert load_scenario(path).sim.stall_stop_s == math.inf


def test_v_formation_with_hungarian_assignment() -> None:
    doc = _doc()
    doc["vehicles"] = [
        {"name": "a", "role": "follower", "start_cells": [90, 10]},
        {"name": "lead", "role": "leader", "start_cells": [50, 95], "goal_cells": [50, 60]},
        {"name": "b", "role": "follower", "start_cells": [10, 10]},
    ]
    doc["formation"] = {"type": "v", "spacing_cells": 10, "heading_deg": 0, "half_angle_deg": 45}
    sc = scenario_from_mapping(doc)
    xy = sc.frame.from_ne(sc.goals_ne_m)
    d = 10 / math.sqrt(2)
    np.testing.assert_allclose(xy[1], [50, 60])
    np.testing.assert_allclose(xy[2], [50 - d, 60 - d])  # b (west) takes the left slot
    np.testing.assert_allclose(xy[0], [50 + d, 60 - d])
    doc["formation"]["spacing_cells"] = 200
    with pytest.raises(ScenarioError, match="inside the map"):
        scenario_from_mapping(doc)

"""Scenarios (experiments, missions) loaded from YAML and validated: the one path every scenario
takes, whether it is a file of its own (``missions/exp*.yaml``: the experiments, the sweep,
``load_scenario``) or a mission's ``scenario`` section (the ground station).

A scenario file has these top-level sections. ``map``, ``obstacles``, ``vehicles``, ``formation``
and ``algorithm`` describe the mission and are reused verbatim by the ground station's mission
file; ``metrics`` and ``sim`` only concern the offline simulator. Positions and sizes are in the
paper's map cells (keys ending in ``_cells``: paper ``x`` east, paper ``y`` north, see
``grid.PaperFrame``); everything else carries its SI unit in the key name.

.. code-block:: yaml

    name: exp1_static
    description: free text
    map:
      size_cells: [100, 100]        # paper x (east) by paper y (north)
      m_per_cell: 1.0               # metres per paper cell (also the planning cell size)
      origin_ned_m: [0.0, 0.0]      # NED (north, east) of paper (0, 0)
      altitude_m: 10.0              # constant flight altitude
      safety_radius_m: 1.5          # obstacle inflation
      vehicle_radius_m: 0.5         # collision radius of one vehicle
      sensor_range_m: .inf          # .inf = the paper's global view
    obstacles:
      static:
        - {type: circle, centre_cells: [25, 20], radius_cells: 6, k_repulsion: 0.2}
        - {type: polygon, vertices_cells: [[40, 60], [60, 60], [60, 63], [40, 63]]}
      moving:
        - {waypoints_cells: [[50, 90], [50, 10]], speed_m_s: 2.5, radius_cells: 3,
           start_time_s: 0.0, loop: false}
    vehicles:
      - {name: green, role: leader, start_cells: [25, 95], goal_cells: [50, 50]}
      - {name: yellow, role: follower, start_cells: [10, 10], goal_cells: [50, 40]}
    formation:
      type: explicit                # goals = vehicles[*].goal_cells
      # type: v                     # slots from the leader's goal_cells, eqs 13-16
      # spacing_cells: 14.142
      # heading_deg: 0.0            # with half_angle_deg, or give theta1_deg and theta2_deg
      # half_angle_deg: 45.0
      # assign: hungarian           # or "order": followers take L1, R1, L2, R2, ...
    algorithm:
      name: fcdapf                  # fcd | fcdapf | fcdapf_geo
      params: {k_att: 1.0, k_vehicle: 0.2}  # any PlannerParams / PotentialParams field
    metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
    sim: {dt_s: 0.02, t_max_s: 150.0, max_speed_m_s: 12.0, max_accel_m_s2: 3.0,
          kp_pos_1_s: 1.5, stop_hold_s: 3.0}   # optional stall_stop_s (s), default never

Three steps, three modules: the YAML is read within the bounds of ``fileformat.limits``
(``fileformat/yaml_reader.py``); its structure is validated by the pydantic model
:class:`~fcdapf_mav.planner.scenario_file.ScenarioFile` (keys, types, defaults, ranges, sizes;
unknown keys are errors, so a typo never silently becomes a default); the checks that relate
values (inside the map, free, one leader, V slots, reachable, ...) build the
:class:`Scenario` (``planner/scenario_build.py``). Every error is a :class:`ScenarioError` naming
the key path (``vehicles[1].goal_cells``), the bad value and what was expected.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from fcdapf_mav.fileformat.problems import FormatError, first_problem
from fcdapf_mav.fileformat.yaml_reader import read_yaml
from fcdapf_mav.planner.errors import ScenarioError
from fcdapf_mav.planner.scenario_build import build_scenario
from fcdapf_mav.planner.scenario_file import MetricsSpec, ScenarioFile, SimSpec
from fcdapf_mav.planner.scenario_spec import (
    ROLES,
    FormationSpec,
    Scenario,
    VehicleSpec,
    steps_per_period,
)

__all__ = [
    "ROLES",
    "FormationSpec",
    "MetricsSpec",
    "Scenario",
    "ScenarioFile",
    "SimSpec",
    "VehicleSpec",
    "build_scenario",
    "load_scenario",
    "read_scenario",
    "read_scenario_file",
    "scenario_from_mapping",
    "steps_per_period",
]


def read_scenario(doc: Any, source: str = "<mapping>") -> ScenarioFile:
    """The structure of a parsed scenario document, validated; raises :class:`ScenarioError`."""
    try:
        return ScenarioFile.model_validate(doc)
    except ValidationError as exc:
        p = first_problem(exc, ScenarioFile)
        raise ScenarioError(p.key_path, p.value, p.expected, source) from None


def read_scenario_file(path: str | Path) -> ScenarioFile:
    """Read a scenario YAML file and validate its structure; raises :class:`ScenarioError`."""
    try:
        doc = read_yaml(Path(path))
    except FormatError as exc:
        raise ScenarioError(exc.key_path, exc.value, exc.expected, str(path)) from None
    return read_scenario(doc, str(path))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file; raises :class:`ScenarioError`."""
    return build_scenario(read_scenario_file(path), str(path))


def scenario_from_mapping(doc: Any, source: str = "<mapping>") -> Scenario:
    """Validate a parsed YAML document (see the module doc) into a :class:`Scenario`."""
    return build_scenario(read_scenario(doc, source), source)

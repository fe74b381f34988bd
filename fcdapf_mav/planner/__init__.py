"""Planner: cell decomposition, potential maps, fuzzy navigation and V formation (no MAVLink).

The paper's contribution (sec. II-III) as a pure library, everything in local NED metres:

* ``grid`` -- approximate cell decomposition, per-vehicle known maps; ``obstacles`` -- static and
  moving obstacles; ``geometry`` -- vectorised signed distances;
* ``potential`` -- the potential maps of Fig. 4 / Fig. 5;
* ``formation`` -- the V formation, eqs 13-16 (typo fixed), and slot assignment;
* ``fuzzy`` -- the skfuzzy rule base compiled into a lookup surface;
* ``algorithms`` -- ``fcd``, ``fcdapf``, ``fcdapf_geo`` (and ``fcd_escape``) behind one interface;
* ``safety`` -- the final setpoint check; ``geodesic`` / ``visibility`` -- shortest paths;
* ``scenario`` -- validated YAML missions; ``sim`` -- the offline simulator; ``metrics``;
  ``experiments`` -- the paper's experiments (``python -m fcdapf_mav.planner.experiments``).

Typical use::

    sc = load_scenario("missions/exp1_static.yaml")
    planner = sc.make_planner("fcdapf")
    out = planner.tick(t_s, pos_ne_m, vel_ne_m_s, moving_ne_m)   # -> PlanOutput, arrays (N, ...)
    result = simulate(sc, "fcdapf")                               # offline, faster than real time
"""

from fcdapf_mav.planner.algorithms import (
    PlannerParams,
    PlanningAlgorithm,
    PlanOutput,
    VehicleStatus,
    available_algorithms,
    make_planner,
)
from fcdapf_mav.planner.errors import (
    NoSafeSetpointError,
    PlannerError,
    PlannerInputError,
    ScenarioError,
    UnknownAlgorithmError,
)
from fcdapf_mav.planner.formation import assign_slots, v_slots, v_slots_for_heading
from fcdapf_mav.planner.grid import GridMap, PaperFrame, World
from fcdapf_mav.planner.metrics import RunMetrics, compute_metrics, lower_bound
from fcdapf_mav.planner.obstacles import (
    CircleObstacle,
    MovingObstacle,
    MovingObstacleSet,
    ObstacleSet,
    PolygonObstacle,
)
from fcdapf_mav.planner.potential import PotentialParams
from fcdapf_mav.planner.scenario import Scenario, load_scenario, scenario_from_mapping
from fcdapf_mav.planner.sim import PointMassModel, SimResult, VehicleModel, simulate

__all__ = [
    "CircleObstacle",
    "GridMap",
    "MovingObstacle",
    "MovingObstacleSet",
    "NoSafeSetpointError",
    "ObstacleSet",
    "PaperFrame",
    "PlanOutput",
    "PlannerError",
    "PlannerInputError",
    "PlannerParams",
    "PlanningAlgorithm",
    "PointMassModel",
    "PolygonObstacle",
    "PotentialParams",
    "RunMetrics",
    "Scenario",
    "ScenarioError",
    "SimResult",
    "UnknownAlgorithmError",
    "VehicleModel",
    "VehicleStatus",
    "World",
    "assign_slots",
    "available_algorithms",
    "compute_metrics",
    "load_scenario",
    "lower_bound",
    "make_planner",
    "scenario_from_mapping",
    "simulate",
    "v_slots",
    "v_slots_for_heading",
]

"""Planning algorithms behind one interface, selected by name (``make_planner("fcdapf", ...)``).

* ``fcd`` -- the paper's baseline (fuzzy + cell decomposition, unweighted map), ``fcd.py``;
* ``fcdapf`` -- the paper's method (potential-field weights) with a local-minimum escape,
  ``fcdapf.py``;
* ``fcdapf_geo`` -- geodesic attraction instead of Euclidean: cannot be trapped, ``fcdapf_geo.py``;
* ``fcd_escape`` -- the FCD map with FCDAPF's escape, to isolate the effect of the weights.
"""

from fcdapf_mav.planner.algorithms import (  # noqa: F401  (registration)
    fcd,
    fcd_escape,
    fcdapf,
    fcdapf_geo,
)
from fcdapf_mav.planner.algorithms.base import GridPotentialPlanner
from fcdapf_mav.planner.algorithms.contract import (
    PlannerParams,
    PlanningAlgorithm,
    PlanOutput,
    VehicleStatus,
)
from fcdapf_mav.planner.algorithms.registry import (
    algorithm_class,
    available_algorithms,
    make_planner,
    register,
)

__all__ = [
    "GridPotentialPlanner",
    "PlanOutput",
    "PlannerParams",
    "PlanningAlgorithm",
    "TickContext",
    "VehicleStatus",
    "algorithm_class",
    "available_algorithms",
    "make_planner",
    "register",
]

"""``fcd``: the paper's baseline, fuzzy + cell decomposition on the unweighted map (Fig. 4).

Our reading of the baseline: each vehicle's map holds only the attraction to its goal (the paper's
``S_G``, distance / ``length_scale_m``); cells of known inflated obstacles, of visible moving
obstacles and off the map are impassable (value = cap). There are no repulsion weights -- those are
what FCDAPF adds. Go-to-goal takes the smallest neighbouring cell; where the vehicle's own cell is
the smallest (a local minimum in front of an obstacle) it holds there: the baseline has no escape.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner.algorithms.base import GridPotentialPlanner
from fcdapf_mav.planner.algorithms.registry import register
from fcdapf_mav.planner.algorithms.window import TickContext


@register
class FCD(GridPotentialPlanner):
    """Fuzzy cell decomposition (paper baseline)."""

    name = "fcd"

    def window_potential(self, ctx: TickContext) -> np.ndarray:
        """Attraction only, capped; impassable cells are masked by the pipeline."""
        return np.minimum(self.euclidean_attraction(ctx), self.params.potential.cap)

"""``fcd_escape``: the FCD baseline map (no potential weights) with FCDAPF's local-minimum escape.

Not in the paper. It isolates the effect of the potential-field weights: ``fcdapf`` versus
``fcd_escape`` differ only in the weights, since both detect "no progress" and follow walls the
same way (``fcdapf.py``), while plain ``fcd`` stays in its first local minimum.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner.algorithms.fcdapf import FCDAPF
from fcdapf_mav.planner.algorithms.registry import register
from fcdapf_mav.planner.algorithms.window import TickContext


@register
class FCDEscape(FCDAPF):
    """Unweighted FCD map + no-progress detection + wall-following escape."""

    name = "fcd_escape"

    def window_potential(self, ctx: TickContext) -> np.ndarray:
        """Attraction only, capped (as ``fcd``)."""
        return np.minimum(self.euclidean_attraction(ctx), self.params.potential.cap)

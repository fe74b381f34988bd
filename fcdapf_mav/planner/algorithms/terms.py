"""The potential terms a grid method composes its window potential from (paper Fig. 4-5).

Attraction to the goal and repulsion from other vehicles, known static obstacles and visible moving
obstacles, each evaluated at the window cells ``(N, K)`` of one tick (:class:`TickContext`) with the
per-vehicle gains the planner holds. A method's ``window_potential`` adds the terms it uses
(``fcd.py``: attraction only; ``fcdapf.py``: all four). The repulsions are
``potential.repulsion``, compiled for the window (``kernels.window_repulsion``, the same sums).
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.algorithms.contract import PlannerParams
from fcdapf_mav.planner.algorithms.window import TickContext
from fcdapf_mav.planner.grid import KnownMaps, World
from fcdapf_mav.planner.potential import attraction


class PotentialTerms:
    """The terms, for a planner that holds these gains and maps (:class:`GridPotentialPlanner`)."""

    world: World
    params: PlannerParams
    known: KnownMaps
    goals_ne_m: np.ndarray
    """(N, 2) goals (m)."""
    k_att: np.ndarray
    """(N,) attraction gains."""
    k_vehicle: np.ndarray
    """(N,) gains of each vehicle's repulsion on the others."""
    k_static: np.ndarray
    """(N, M) per static obstacle repulsion gains (the same row for every vehicle)."""
    k_moving: np.ndarray
    """(N, Mm) per moving obstacle repulsion gains (the same row for every vehicle)."""

    def vehicle_repulsion(self, ctx: TickContext, mask: np.ndarray | None = None) -> np.ndarray:
        """Sum of ``k_Rj / (d_j / L)`` over each vehicle's neighbours at the window cells ``(N,
        K)``; ``mask (N, J)`` (default ``ctx.nb_mask``) says which neighbours count."""
        return kernels.window_repulsion(
            ctx.nb_dist,
            self.k_vehicle[ctx.nb],
            self.params.potential.length_scale_m,
            ctx.nb_mask if mask is None else mask,
        )

    def static_repulsion(self, ctx: TickContext) -> np.ndarray:
        """Sum of ``k_o / (d_o / L)`` over each vehicle's known static obstacles ``(N, K)``."""
        if not len(self.world.static):
            return np.zeros(ctx.cells.shape[:2])
        sd = self.world.static.signed_distance(ctx.centres) - self.world.safety_radius_m
        return kernels.window_repulsion(
            sd,
            self.k_static,
            self.params.potential.length_scale_m,
            self.known.known,
        )

    def moving_repulsion(self, ctx: TickContext, mask: np.ndarray | None = None) -> np.ndarray:
        """Sum of ``k / (d / L)`` over the visible moving obstacles ``(N, K)``; ``mask (N, Mm)``
        (default ``ctx.moving_visible``) says which obstacles count."""
        if ctx.moving_sd.shape[-1] == 0:
            return np.zeros(ctx.cells.shape[:2])
        return kernels.window_repulsion(
            ctx.moving_sd,
            self.k_moving,
            self.params.potential.length_scale_m,
            ctx.moving_visible if mask is None else mask,
        )

    def euclidean_attraction(self, ctx: TickContext) -> np.ndarray:
        """The paper's ``S_G`` at the window cells ``(N, K)``."""
        return attraction(
            ctx.centres,
            self.goals_ne_m[:, None, :],
            self.k_att[:, None],
            self.params.potential.length_scale_m,
        )

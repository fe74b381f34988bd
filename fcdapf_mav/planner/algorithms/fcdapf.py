"""``fcdapf``: the paper's method, fuzzy + cell decomposition + artificial potential field (Fig. 5),
with "no progress" detection and a wall-following escape from local minima.

Potential of vehicle ``i`` at a cell ``c`` (``potential.py``; ``L`` = ``length_scale_m``)::

    U_i(c) = k_att_i |c - g_i| / L + sum_j k_Rj L / |c - p_j| + sum_o k_o L / d_o(c)
             + sum_m k_m L / d_m(c),                                   U_i := min(U_i, cap)

Potential fields have local minima (in front of a wall, inside a U): go-to-goal stops in a cell
lower than all its neighbours. Escape method (a Bug-2-like boundary following on the known grid):

* *Detection*: a vehicle makes no progress when its distance to goal has not dropped by
  ``no_progress_min_m`` for ``no_progress_window_s`` while it is outside its capture radius. While
  a moving obstacle is within ``MOVING_INFLUENCE_M`` and moving, the detector is reset (being pushed
  by it is not a local minimum) and the best distance so far restarts from the current one.
* *Approach*: it then ignores the potential and steps through free cells toward the goal (the
  8-neighbour closest to the goal bearing) until that cell is blocked.
* *Follow*: it turns away from the blocking cell by 90 deg and follows the boundary with a fixed
  hand (left on the 1st, 3rd, ... escape, right on the 2nd, ...): at each new cell it tries, in
  order, the directions hand-side 90 deg, 45 deg, straight on, and away 45, 90, 135, 180 deg, and
  takes the first free one. Diagonal steps need both side cells free (no corner cutting). Other
  vehicles' discs of radius ``min_separation_m`` count as walls, so the escape never drives into a
  neighbour. The speed is capped at ``escape_speed_m_s`` so that no cell is skipped; if no wall is
  adjacent (just past a corner) the same rule turns the vehicle back toward it, and only after 8
  such cells in a row (the "wall" was a vehicle or moving obstacle that left) does it go back to
  *Approach*.
* *Leave*: as soon as the vehicle is ``wall_leave_margin_m`` closer to its goal than it had ever
  been when the escape started, it returns to the potential descent. The bar only drops, so
  successive escapes make progress; after ``wall_max_duration_s`` on one wall the hand is reversed.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.algorithms.base import GridPotentialPlanner
from fcdapf_mav.planner.algorithms.contract import VehicleStatus
from fcdapf_mav.planner.algorithms.registry import register
from fcdapf_mav.planner.algorithms.window import CENTRE, WINDOW_OFFSETS, TickContext
from fcdapf_mav.planner.geometry import bearing, norm

DESCENT, APPROACH, FOLLOW = 0, 1, 2
MOVING_INFLUENCE_M = 10.0
"""Within this distance of a moving obstacle's inflated disc, no progress is not a minimum (m)."""
_WALL_CODES = np.array(
    [APPROACH, FOLLOW, CENTRE, VehicleStatus.LOCAL_MINIMUM, VehicleStatus.ESCAPING], dtype=np.int64
)
"""The codes ``kernels.wall_follow`` uses (it calls nothing outside its file)."""


@register
class FCDAPF(GridPotentialPlanner):
    """Fuzzy cell decomposition with potential-field weights and a local-minimum escape."""

    name = "fcdapf"

    def on_goals_changed(self) -> None:
        """Reset the progress trackers and any escape in progress."""
        n = self.n
        self.mode = np.zeros(n, dtype=np.int8)  # (N,) DESCENT / APPROACH / FOLLOW
        self.escapes = np.zeros(n, dtype=np.int64)  # (N,) escapes started per vehicle
        self._hand = np.ones(n, dtype=np.int64)
        self._dir = np.zeros(n, dtype=np.int64)
        self._wall_cell = np.full((n, 2), -1, dtype=np.intp)
        self._d_leave = np.full(n, np.inf)
        self._t_enter = np.zeros(n)
        self._ref_dist = np.full(n, np.nan)
        self._t_ref = np.full(n, np.nan)
        self._best = np.full(n, np.inf)
        self._lost = np.zeros(n, dtype=np.int64)

    def window_potential(self, ctx: TickContext) -> np.ndarray:
        """Attraction + vehicle, static and moving obstacle repulsion, capped (Fig. 5)."""
        u = (
            self.euclidean_attraction(ctx)
            + self.vehicle_repulsion(ctx)
            + self.static_repulsion(ctx)
            + self.moving_repulsion(ctx)
        )
        return np.minimum(u, self.params.potential.cap)

    def adjust_targets(
        self, ctx: TickContext, target_ne_m: np.ndarray, status: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Run the no-progress detector and the wall-following escape (module doc)."""
        p = self.params
        t, d = ctx.t_s, ctx.dist_goal
        fresh = np.isnan(self._t_ref)
        self._t_ref[fresh] = t
        self._ref_dist[fresh] = d[fresh]
        self._best = np.minimum(self._best, d)

        # A moving obstacle pushing the vehicle around is not a local minimum: while one is close
        # and moving, progress is measured afresh from where the vehicle is.
        pushed = self._near_moving(ctx)
        self._best[pushed] = d[pushed]
        descent = self.mode == DESCENT
        near = (d <= p.capture_radius_m) | pushed
        improved = descent & ((d < self._ref_dist - p.no_progress_min_m) | near)
        self._t_ref[improved] = t
        self._ref_dist[improved] = d[improved]
        stuck = descent & ~near & (t - self._t_ref > p.no_progress_window_s)
        if stuck.any():
            self.mode[stuck] = APPROACH
            self._d_leave[stuck] = self._best[stuck] - p.wall_leave_margin_m
            self._hand[stuck] = np.where(self.escapes[stuck] % 2 == 0, 1, -1)
            self.escapes[stuck] += 1
            self._t_enter[stuck] = t
            self._wall_cell[stuck] = -1
            self._lost[stuck] = 0

        walling = self.mode != DESCENT
        leave = walling & (d < self._d_leave)
        if leave.any():
            self.mode[leave] = DESCENT
            self._t_ref[leave] = t
            self._ref_dist[leave] = d[leave]
        walling &= ~leave
        if not walling.any():
            return target_ne_m, status

        too_long = walling & (t - self._t_enter > p.wall_max_duration_s)
        self._hand[too_long] *= -1
        self._dir[too_long] = (self._dir[too_long] + 4) % 8
        self._t_enter[too_long] = t

        free = ~ctx.blocked
        if ctx.nb.shape[1]:
            near_vehicle = (ctx.nb_dist < p.min_separation_m) & ctx.nb_mask[:, None, :]
            free &= ~near_vehicle.any(axis=-1)
        dir_free = free[:, :8].copy()
        diag = np.arange(1, 8, 2)
        dir_free[:, diag] &= free[:, diag - 1] & free[:, (diag + 1) % 8]
        goal_dir = np.round(bearing(self.goals_ne_m - ctx.pos) / (np.pi / 4)).astype(np.int64) % 8

        grid = self.world.grid
        # A vehicle with no free cell around it keeps the pipeline's "nearest free cell" target.
        walling &= free.any(axis=1)
        # one compiled call for every escaping vehicle: with a hundred vehicles dozens escape at
        # once, and a loop over them in Python was the tick's one cost growing per vehicle in
        # Python calls (a fifth of the tick at 100 vehicles, docs/performance-gcs.md)
        kernels.wall_follow(
            np.flatnonzero(walling),
            np.ascontiguousarray(ctx.cell, dtype=np.intp),
            np.ascontiguousarray(free),
            dir_free,
            goal_dir,
            WINDOW_OFFSETS,
            self.mode,
            self._lost,
            self._dir,
            self._hand,
            self._wall_cell,
            status,
            target_ne_m,
            grid.origin,
            float(grid.cell_m),
            _WALL_CODES,
        )
        return target_ne_m, status

    def _near_moving(self, ctx: TickContext) -> np.ndarray:
        """``(N,)`` bool: a visible obstacle moving faster than 0.2 m/s is within
        ``MOVING_INFLUENCE_M`` of the vehicle's inflated-disc distance."""
        if ctx.moving_ne_m.shape[0] == 0:
            return np.zeros(self.n, dtype=bool)
        moving = norm(ctx.moving_vel_ne_m_s) > 0.2
        d = norm(ctx.pos[:, None, :] - ctx.moving_ne_m[None])
        close = d - self.moving_radii_infl_m < MOVING_INFLUENCE_M
        return (close & moving[None, :] & ctx.moving_visible).any(axis=1)

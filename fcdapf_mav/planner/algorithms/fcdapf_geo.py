"""``fcdapf_geo``: FCDAPF with a geodesic attraction, the beyond-the-paper variant that cannot be
trapped by static obstacles.

The Euclidean attraction ``|c - g| / L`` is replaced by the geodesic distance from the cell to the
goal through the vehicle's *known free* cells (``geodesic.py``: 16-neighbour Dijkstra, no corner
cutting), so the attraction already bends around every known obstacle and has a single minimum, the
goal. Cells within ``CLEARANCE_RADIUS_M`` of an occupied cell cost up to ``1 + CLEARANCE_WEIGHT``
times more to cross, so the shortest path keeps a few metres from obstacles where there is room
(the fuzzy layer slows down close to obstacles, so hugging them is not faster); the field is still
a shortest-path distance with a single minimum.
A visible moving obstacle blocks the cells of the corridor its inflated disc will sweep in the next
``corridor_horizon_s`` (velocity estimated from the last two ticks), so a vehicle ahead of it leaves
the corridor sideways (to the nearest free cell) instead of fleeing in front of it, and a goal
inside the corridor is not held. Static-obstacle repulsion is dropped (the geodesic term and the
inflated occupancy already keep the vehicle off obstacles; repulsion there is what creates local
minima). Repulsion from other vehicles and from visible moving obstacles is kept as in FCDAPF::

    U_i(c) = k_att_i G_i(c) / L + sum_j k_Rj L / |c - p_j| + sum_m k_m L / d_m(c)
    U_i := min(U_i, cap)

``G_i`` is recomputed only when vehicle ``i``'s goal or known map changes; fields are shared between
vehicles with the same goal cell and known set. Memory is one float32 map per distinct field.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner.algorithms.base import GridPotentialPlanner
from fcdapf_mav.planner.algorithms.contract import EN_ROUTE
from fcdapf_mav.planner.algorithms.registry import register
from fcdapf_mav.planner.algorithms.window import CENTRE, TickContext
from fcdapf_mav.planner.geodesic import clearance_cost, geodesic_distance
from fcdapf_mav.planner.geometry import clamp

CLEARANCE_RADIUS_M = 3.0
"""Cells closer than this to an occupied cell cost more to cross (m)."""
CLEARANCE_WEIGHT = 1.0
"""Extra cost of a cell touching an occupied one (a multiplier of 1 + weight)."""


@register
class FCDAPFGeo(GridPotentialPlanner):
    """Geodesic-attraction FCDAPF."""

    name = "fcdapf_geo"
    corridor_horizon_s = 3.0
    """Moving obstacles block the corridor they will sweep in the next 3 s, so a vehicle in front
    of one steps out of its way sideways instead of being pushed ahead of it."""

    def on_goals_changed(self) -> None:
        """Recompute every vehicle's geodesic field."""
        self._cache: dict[tuple[int, int, int], np.ndarray] = {}
        self._costs: dict[int, np.ndarray] = {}
        self._keys: list[tuple[int, int, int]] = [(-1, -1, -1)] * self.n
        self._refresh(np.ones(self.n, dtype=bool))

    def on_known_map_changed(self, changed: np.ndarray) -> None:
        """Recompute the fields of the vehicles whose known map grew."""
        self._refresh(changed)

    def _refresh(self, which: np.ndarray) -> None:
        grid = self.world.grid
        goal_cells = np.clip(grid.cell_of(self.goals_ne_m), 0, np.array(grid.shape) - 1)
        for i in np.flatnonzero(which):
            key = (self.known.layer_key(i), int(goal_cells[i, 0]), int(goal_cells[i, 1]))
            if key not in self._cache:
                free = ~self.known.occupancy(i)
                cost = self._costs.get(key[0])
                if cost is None:
                    cost = clearance_cost(free, grid.cell_m, CLEARANCE_RADIUS_M, CLEARANCE_WEIGHT)
                    self._costs[key[0]] = cost
                field = geodesic_distance(free, (key[1], key[2]), grid.cell_m, cost)
                self._cache[key] = field.astype(np.float32)
            self._keys[i] = key
        used = list(dict.fromkeys(self._keys))
        self._cache = {k: self._cache[k] for k in used}
        index = {k: f for f, k in enumerate(used)}
        self._fields = np.stack([self._cache[k] for k in used])
        self._field_id = np.array([index[k] for k in self._keys], dtype=np.intp)

    def geodesic_field(self, i: int) -> np.ndarray:
        """Geodesic distance (m) to vehicle ``i``'s goal, ``(n_north, n_east)``, ``inf`` =
        unreachable."""
        return self._fields[self._field_id[i]]

    def window_potential(self, ctx: TickContext) -> np.ndarray:
        """Geodesic attraction + vehicle and moving-obstacle repulsion, capped; unreachable =
        inf."""
        grid = self.world.grid
        ci = clamp(ctx.cells[..., 0], 0, grid.n_north - 1)
        cj = clamp(ctx.cells[..., 1], 0, grid.n_east - 1)
        g = self._fields[self._field_id[:, None], ci, cj].astype(np.float64)
        lost = ~np.isfinite(g).any(axis=1)
        if lost.any():
            # The vehicle's own region is cut off from its goal: fall back to the Euclidean term.
            g[lost] = self.euclidean_attraction(ctx)[lost] * (
                self.params.potential.length_scale_m / self.k_att[lost, None]
            )
        u = self.k_att[:, None] * g / self.params.potential.length_scale_m
        u = u + self.vehicle_repulsion(ctx) + self.moving_repulsion(ctx)
        return np.where(np.isfinite(g), np.minimum(u, self.params.potential.cap), np.inf)

    def adjust_targets(
        self, ctx: TickContext, target_ne_m: np.ndarray, status: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Any-angle descent: head along the potential's central-difference gradient.

        Where the four orthogonal neighbours are passable and below the cap, the target becomes one
        cell along ``-grad U`` (instead of the best of 8 fixed directions), provided that point lies
        in a passable cell of the window that can be reached without cutting a corner. Elsewhere the
        discrete choice stands.
        """
        u = ctx.window_u
        if u is None:
            return target_ne_m, status
        cap = self.params.potential.cap
        cell_m = self.world.grid.cell_m
        orth = u[:, [0, 4, 2, 6]]  # N, S, E, W
        ok = np.all(orth < cap, axis=1) & (status == EN_ROUTE)
        orth = np.where(ok[:, None], orth, 0.0)
        grad = np.stack([orth[:, 0] - orth[:, 1], orth[:, 2] - orth[:, 3]], axis=1) / (2 * cell_m)
        norm = np.linalg.norm(grad, axis=1)
        ok &= norm > 1e-12
        if not ok.any():
            return target_ne_m, status
        direction = -grad / np.maximum(norm, 1e-12)[:, None]
        cand = ctx.pos + cell_m * direction
        off = self.world.grid.cell_of(cand) - ctx.cell
        ok &= np.all(np.abs(off) <= 1, axis=1)
        k = _WINDOW_INDEX[np.clip(off[:, 0], -1, 1) + 1, np.clip(off[:, 1], -1, 1) + 1]
        rows = np.arange(self.n)
        free = ~ctx.blocked
        ok &= free[rows, k]
        diag = (off[:, 0] != 0) & (off[:, 1] != 0)
        side_a = _WINDOW_INDEX[np.clip(off[:, 0], -1, 1) + 1, 1]
        side_b = _WINDOW_INDEX[1, np.clip(off[:, 1], -1, 1) + 1]
        ok &= ~diag | (free[rows, side_a] & free[rows, side_b])
        ok &= k != CENTRE
        target_ne_m = np.where(ok[:, None], cand, target_ne_m)
        return target_ne_m, status


# Window index of the offset (d_north + 1, d_east + 1), matching window.WINDOW_OFFSETS.
_WINDOW_INDEX = np.array([[5, 4, 3], [6, 8, 2], [7, 0, 1]], dtype=np.intp)

"""``fcdapf_geo``: FCDAPF with a geodesic attraction, the beyond-the-paper variant that cannot be
trapped by static obstacles, with a speed law tuned on the sweep (``docs/planner.md``).

**Potential.** The Euclidean attraction ``|c - g| / L`` is replaced by the geodesic distance from
the cell to the goal through the vehicle's *known free* cells (``geodesic.py``: 16-neighbour
Dijkstra, no corner cutting), so the attraction already bends around every known obstacle and has
a single minimum, the goal. Cells within ``CLEARANCE_RADIUS_M`` of an occupied cell cost up to ``1 +
CLEARANCE_WEIGHT`` times more to cross, so the shortest path keeps off obstacles where that costs
little; the field is still a shortest-path distance with a single minimum. Static-obstacle
repulsion is dropped (the geodesic term and the inflated occupancy already keep the vehicle off
obstacles; repulsion there is what creates local minima). Repulsion from other vehicles and from
visible moving obstacles that move is kept as in FCDAPF::

    U_i(c) = k_att_i G_i(c) / L + sum_j k_Rj L / |c - p_j| + sum_m k_m L / d_m(c)
    U_i := min(U_i, cap)

**Moving obstacles.** A visible moving obstacle blocks the cells of the corridor its inflated disc
will sweep in the next ``corridor_horizon_s`` (velocity estimated from the last two ticks); a
vehicle inside a corridor steps out of it sideways (:meth:`FCDAPFGeo._nearest_free`) instead of
fleeing in front of the obstacle, a vehicle approaching a corridor brakes for it, and a goal inside
the corridor is not held. An obstacle that has stopped no longer repels (it is kept off like a
static one).

**Stalls.** The field knows only static obstacles, so a vehicle can wait behind vehicles parked
in their slots (their repulsion and the braking distance hold it). A vehicle still for ``STALL_S``
outside the capture radius gets its field recomputed with the cells around the still vehicles
near it, and around visible stopped moving obstacles, ``AVOID_COST`` times dearer, and the still
vehicles it now routes around stop repelling it (braking still keeps the separation).

**Speed law** (:meth:`FCDAPFGeo.commanded_speed`; the sweep showed the time over the lower bound
going to slowing early): the fuzzy speed of the clearance (the goal distance is left to the arrival
profile), times ``cos`` of the heading error; capped by the braking distances to static obstacles
*along the direction of travel* (:meth:`FCDAPFGeo._free_ahead`), to approached moving-obstacle
corridors, and to each approached neighbour less what the neighbour's own closing speed needs; and
by the arrival profile, which brakes at ``GOAL_BRAKE_ACCEL_M_S2`` to ``ARRIVAL_SPEED_M_S`` at
``ARRIVAL_RADIUS_M`` from the goal (inside the default formation tolerance of 1 m) and flies the
capture radius straight at the goal on it. The heading correction is the fuzzy one.

``G_i`` is recomputed only when vehicle ``i``'s goal or known map changes, or when it stalls;
fields are shared between vehicles with the same goal cell, known set and routed-around discs.
Memory is one float32 map per distinct field.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner.algorithms.base import GridPotentialPlanner
from fcdapf_mav.planner.algorithms.contract import EN_ROUTE
from fcdapf_mav.planner.algorithms.registry import register
from fcdapf_mav.planner.algorithms.window import CENTRE, TickContext
from fcdapf_mav.planner.geodesic import clearance_cost, geodesic_distance
from fcdapf_mav.planner.geometry import clamp, norm, segment_distance
from fcdapf_mav.planner.safety import is_safe

CLEARANCE_RADIUS_M = 3.0
"""Cells closer than this to an occupied cell cost more to cross (m)."""
CLEARANCE_WEIGHT = 0.2
"""Extra cost of a cell touching an occupied one (a multiplier of 1 + weight)."""
ARRIVAL_RADIUS_M = 0.6
"""The braking to the goal ends this far from it, at ``ARRIVAL_SPEED_M_S`` (m)."""
ARRIVAL_SPEED_M_S = 0.2
"""Speed at ``ARRIVAL_RADIUS_M``, then down to 0 at the goal (m/s)."""
GOAL_BRAKE_ACCEL_M_S2 = 2.5
"""Deceleration of the approach to the goal (m/s^2)."""
GOAL_LAG_S = 0.2
"""The braking to the goal starts this much flight early (at the measured speed) (s)."""
STALL_S = 1.0
"""A vehicle still for this long outside the capture radius replans around the still vehicles
near it (s)."""
STILL_SPEED_M_S = 0.2
"""Below this speed a vehicle counts as still (m/s)."""
AVOID_RANGE_M = 10.0
"""Still vehicles within this distance of a stalled one are routed around (m)."""
AVOID_RADIUS_M = 3.0
"""Radius of the dearer disc around each of them (m)."""
AVOID_COST = 20.0
"""Cost multiplier of the cells of those discs."""
HEADING_MIN_FRAC = 0.3
"""Floor of the heading factor ``cos(error)`` of the speed."""
_FUZZY_FAR_M = 25.0
"""Goal distance given to the fuzzy speed ("far": the arrival profile does the slowing)."""
_RAY_ITERATIONS = 8
"""Sphere-tracing steps of the free distance ahead."""
_PROBE_M = 0.5
"""Probe step that decides whether a move approaches an obstacle or a corridor (m)."""


@register
class FCDAPFGeo(GridPotentialPlanner):
    """Geodesic-attraction FCDAPF."""

    name = "fcdapf_geo"
    corridor_horizon_s = 3.0
    """Moving obstacles block the corridor they will sweep in the next 3 s, so a vehicle in front
    of one steps out of its way sideways instead of being pushed ahead of it."""

    def on_goals_changed(self) -> None:
        """Recompute every vehicle's geodesic field."""
        self._cache: dict[tuple, np.ndarray] = {}
        self._costs: dict[int, np.ndarray] = {}
        self._keys: list[tuple] = [()] * self.n
        self._avoid: list[tuple[tuple[int, int, float], ...]] = [()] * self.n
        self._still_s = np.zeros(self.n)
        self._still_t = np.nan
        self._routed_around = np.zeros((self.n, self.n), dtype=bool)
        self._leaving = np.zeros(self.n, dtype=bool)
        p = self.params
        # the free distance ahead looks as far as a stop from cruise speed, plus two periods
        self._ray_reach_m = p.cruise_speed_m_s**2 / (2.0 * p.brake_accel_m_s2) + (
            2.0 * p.cruise_speed_m_s * p.planner_period_s
        )
        self._refresh(np.ones(self.n, dtype=bool))

    def on_known_map_changed(self, changed: np.ndarray) -> None:
        """Recompute the fields of the vehicles whose known map grew."""
        self._refresh(changed)

    def _refresh(self, which: np.ndarray) -> None:
        grid = self.world.grid
        goal_cells = np.clip(grid.cell_of(self.goals_ne_m), 0, np.array(grid.shape) - 1)
        for i in np.flatnonzero(which):
            key = (
                self.known.layer_key(i),
                int(goal_cells[i, 0]),
                int(goal_cells[i, 1]),
                self._avoid[i],
            )
            if key not in self._cache:
                free = ~self.known.occupancy(i)
                cost = self._costs.get(key[0])
                if cost is None:
                    cost = clearance_cost(free, grid.cell_m, CLEARANCE_RADIUS_M, CLEARANCE_WEIGHT)
                    self._costs[key[0]] = cost
                if key[3]:
                    cost = cost * self._avoid_cost(key[3])
                field = geodesic_distance(free, (key[1], key[2]), grid.cell_m, cost)
                self._cache[key] = field.astype(np.float32)
            self._keys[i] = key
        used = list(dict.fromkeys(self._keys))
        self._cache = {k: self._cache[k] for k in used}
        index = {k: f for f, k in enumerate(used)}
        self._fields = np.stack([self._cache[k] for k in used])
        self._field_id = np.array([index[k] for k in self._keys], dtype=np.intp)

    def _avoid_cost(self, discs: tuple[tuple[int, int, float], ...]) -> np.ndarray:
        """Cost multiplier ``(n_north, n_east)``: ``AVOID_COST`` in the cells whose centres are
        within ``radius_m`` of the centre of cell ``(i, j)`` for each ``(i, j, radius_m)`` of
        ``discs``, 1 elsewhere."""
        grid = self.world.grid
        mult = np.ones(grid.shape)
        for ci, cj, radius_m in discs:
            r = int(np.ceil(radius_m / grid.cell_m))
            off = np.arange(-r, r + 1)
            di, dj = np.meshgrid(off, off, indexing="ij")
            disc = np.hypot(di, dj) * grid.cell_m <= radius_m
            ii, jj = ci + di[disc], cj + dj[disc]
            on = (ii >= 0) & (ii < grid.n_north) & (jj >= 0) & (jj < grid.n_east)
            mult[ii[on], jj[on]] = AVOID_COST
        return mult

    def _replan_stalled(self, ctx: TickContext) -> None:
        """A vehicle still for ``STALL_S`` outside the capture radius waits behind other vehicles
        or a moving obstacle that has stopped (their repulsion and the braking distance to them
        stop it; the field knows only static obstacles): its field is recomputed with the cells
        around the still vehicles near it and around the visible still moving obstacles
        ``AVOID_COST`` times dearer, so its path goes around them where there is room. The field
        keeps its single minimum (costs only scale path lengths)."""
        dt = ctx.t_s - self._still_t if np.isfinite(self._still_t) else 0.0
        self._still_t = ctx.t_s
        speed = norm(ctx.vel)
        slow = speed < STILL_SPEED_M_S
        waiting = slow & (ctx.dist_goal > self.params.capture_radius_m)
        self._still_s = np.where(waiting, self._still_s + dt, 0.0)
        stalled = self._still_s >= STALL_S
        if not stalled.any():
            return
        grid = self.world.grid
        top = np.array(grid.shape) - 1
        cells = np.clip(grid.cell_of(ctx.pos), 0, top)
        parked = np.zeros(0, dtype=bool)
        if ctx.moving_ne_m.shape[0]:
            parked = norm(ctx.moving_vel_ne_m_s) < STILL_SPEED_M_S
            obstacle_cells = np.clip(grid.cell_of(ctx.moving_ne_m), 0, top)
            obstacle_radii = self.moving_radii_infl_m + grid.half_diagonal_m
        for i in np.flatnonzero(stalled):
            near = slow & (norm(ctx.pos - ctx.pos[i]) < AVOID_RANGE_M)
            near[i] = False
            new = {(int(c[0]), int(c[1]), AVOID_RADIUS_M) for c in cells[near]}
            for j in np.flatnonzero(parked & ctx.moving_visible[i]):
                c = obstacle_cells[j]
                new.add((int(c[0]), int(c[1]), float(obstacle_radii[j])))
            # cumulative: routing around one group must not reopen the gap routed around before
            self._avoid[i] = tuple(sorted(new.union(self._avoid[i])))
            self._routed_around[i] |= near
            self._still_s[i] = 0.0
        self._refresh(stalled)

    def _vehicle_repulsion(self, ctx: TickContext) -> np.ndarray:
        """The vehicles' repulsion, less that of the still vehicles a stalled vehicle's field
        already routes around (their repulsion is what stopped it; braking still keeps the
        separation)."""
        if not self._routed_around.any():
            return self.vehicle_repulsion(ctx)
        rows = np.arange(self.n)[:, None]
        still = norm(ctx.vel) < STILL_SPEED_M_S
        drop = self._routed_around[rows, ctx.nb] & still[ctx.nb]
        return self.vehicle_repulsion(ctx, ctx.nb_mask & ~drop)

    def _moving_repulsion(self, ctx: TickContext) -> np.ndarray:
        """The repulsion of the visible moving obstacles that move: one that has stopped is an
        obstacle like the static ones, kept off by its blocked disc and, for a vehicle that
        stalls, by its field (its repulsion would hold a goal near it out of reach)."""
        moving = norm(ctx.moving_vel_ne_m_s) >= STILL_SPEED_M_S
        return self.moving_repulsion(ctx, ctx.moving_visible & moving[None, :])

    def geodesic_field(self, i: int) -> np.ndarray:
        """Geodesic distance (m) to vehicle ``i``'s goal, ``(n_north, n_east)``, ``inf`` =
        unreachable."""
        return self._fields[self._field_id[i]]

    def window_potential(self, ctx: TickContext) -> np.ndarray:
        """Geodesic attraction + vehicle and moving-obstacle repulsion, capped; unreachable =
        inf."""
        # which vehicles head out of a corridor this tick: _nearest_free sets it, the speed law
        # (later in the same tick) reads it
        self._leaving = np.zeros(self.n, dtype=bool)
        self._replan_stalled(ctx)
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
        u = u + self._vehicle_repulsion(ctx) + self._moving_repulsion(ctx)
        return np.where(np.isfinite(g), np.minimum(u, self.params.potential.cap), np.inf)

    def commanded_speed(
        self,
        ctx: TickContext,
        direction: np.ndarray,
        clearance_m: np.ndarray,
        heading_error_rad: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The speed law of the module doc: the fuzzy speed of the clearance times the heading
        factor, capped by the braking distances (clearance along ``direction``, moving-obstacle
        corridors, neighbours) and by the arrival profile; the fuzzy heading correction."""
        p = self.params
        frac, turn = self.surface.lookup(
            np.full(self.n, _FUZZY_FAR_M), clearance_m, np.zeros(self.n)
        )
        _, turn = self.surface.lookup(
            np.full(self.n, _FUZZY_FAR_M), np.full(self.n, 1e9), heading_error_rad
        )
        frac = frac * np.maximum(np.cos(heading_error_rad), HEADING_MIN_FRAC)
        speed_now = norm(ctx.vel)
        reaction = speed_now * p.planner_period_s
        brake = np.sqrt(2.0 * p.brake_accel_m_s2 * np.maximum(clearance_m - reaction, 0.0))
        speed = np.minimum(clamp(frac, 0.0, 1.0) * p.cruise_speed_m_s, brake)
        # a vehicle leaving a corridor is not arriving: its goal's profile would hold it there
        arrival = np.where(self._leaving, np.inf, _arrival_profile(ctx.dist_goal, speed_now))
        speed = np.minimum(speed, arrival)
        speed = np.minimum(speed, self._corridor_brake(ctx, direction, reaction))
        return np.minimum(speed, self._mutual_brake(ctx, reaction)), turn

    def _corridor_brake(
        self, ctx: TickContext, direction: np.ndarray, reaction_m: np.ndarray
    ) -> np.ndarray:
        """Speed cap ``(N,)`` (m/s): the braking distance to each visible moving obstacle's
        corridor (the inflated disc swept over ``corridor_horizon_s``) that the vehicle's move
        along ``direction (N, 2)`` approaches. The disc alone is not enough: a vehicle braking for
        where the obstacle is still meets it where it will be."""
        if ctx.moving_ne_m.shape[0] == 0:
            return np.full(self.n, np.inf)
        p = self.params
        a, b = ctx.moving_ne_m, ctx.moving_end_ne_m
        probe = ctx.pos + _PROBE_M * direction
        d0 = segment_distance(ctx.pos, a, b) - self.moving_radii_infl_m
        d1 = segment_distance(probe, a, b) - self.moving_radii_infl_m
        approached = ctx.moving_visible & (d1 < d0)
        cap = np.sqrt(2.0 * p.brake_accel_m_s2 * np.maximum(d0 - reaction_m[:, None], 0.0))
        return np.where(approached, cap, np.inf).min(axis=1)

    def _mutual_brake(self, ctx: TickContext, reaction_m: np.ndarray) -> np.ndarray:
        """Speed cap ``(N,)`` (m/s) toward each approached neighbour. Two vehicles closing in
        brake into the same gap, so a vehicle keeps for itself only what the neighbour's own
        closing speed leaves of the braking distance: ``v^2 <= 2 a (d - min_separation -
        reaction) - v_other^2``."""
        p = self.params
        if not ctx.nb.shape[1]:
            return np.full(self.n, np.inf)
        rel = ctx.pos[ctx.nb] - ctx.pos[:, None, :]  # (N, J, 2) toward each neighbour
        dist = norm(rel)
        e = rel / np.maximum(dist, 1e-9)[..., None]
        own = (ctx.vel[:, None, :] * e).sum(axis=-1)
        other = -(ctx.vel[ctx.nb] * e).sum(axis=-1)
        # only a pair that closes in: vehicles flying abreast to neighbouring slots do not brake
        closing = ctx.nb_mask & (own > 0.0) & (other > 0.0)
        room = dist - p.min_separation_m - reaction_m[:, None]
        cap = np.sqrt(np.maximum(2.0 * p.brake_accel_m_s2 * room - other**2, 0.0))
        return np.where(closing, cap, np.inf).min(axis=1)

    def _clearance(
        self, ctx: TickContext, direction: np.ndarray, static: bool = True
    ) -> np.ndarray:
        """The pipeline's approached clearance to vehicles and moving obstacles; static obstacles
        count by the free distance *along* ``direction (N, 2)`` (a Euclidean clearance brakes for
        every obstacle beside a path that merely passes it)."""
        dynamic = super()._clearance(ctx, direction, static=False)
        if not static or not len(self.world.static):
            return dynamic
        return np.minimum(dynamic, self._free_ahead(ctx.pos, direction))

    def _free_ahead(self, pos: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """Distance ``(N,)`` (m) from ``pos`` along ``direction`` to the first known static
        obstacle inflated by the safety radius, by sphere tracing (each step is the distance to
        the nearest such obstacle, so it never steps past one: a lower bound), capped at the
        stopping distance from the cruise speed."""
        reach = self._ray_reach_m
        safety = self.world.safety_radius_m
        static = self.world.static
        sd0, sd1 = static.signed_distance(np.stack([pos, pos + _PROBE_M * direction]))
        # a convex obstacle the first step moves away from is never met further along the ray
        ahead = self.known.known & (sd1 < sd0)
        s = np.zeros(self.n)
        for _ in range(_RAY_ITERATIONS):
            sd = static.signed_distance(pos + s[:, None] * direction)
            gap = np.where(ahead, sd, np.inf).min(axis=1) - safety
            s = np.minimum(s + np.maximum(gap, 0.0), reach)
        return np.where(s >= reach, 1e9, s)

    def _nearest_free(self, i: int, ctx: TickContext) -> np.ndarray:
        """Inside a moving obstacle's corridor, step out of it *sideways*: to the point beside the
        obstacle's path, on the vehicle's side of it, just outside the inflated disc. The nearest
        free cell is often ahead of the obstacle, where the corridor reaches next tick, so heading
        there flees in front of it. Falls back to the nearest free cell when that point is not
        free (a known obstacle, another corridor, off the map)."""
        self._leaving[i] = True
        if ctx.moving_ne_m.shape[0] == 0:
            return super()._nearest_free(i, ctx)
        pos = ctx.pos[i]
        a, b = ctx.moving_ne_m, ctx.moving_end_ne_m
        gap = segment_distance(pos[None], a, b)[0] - self.moving_radii_infl_m
        gap = np.where(ctx.moving_visible[i], gap, np.inf)
        j = int(np.argmin(gap))
        grid = self.world.grid
        # blocked by a corridor: the cells around the vehicle are covered (moving_window)
        if not gap[j] < grid.half_diagonal_m + grid.cell_m:
            return super()._nearest_free(i, ctx)
        along = b[j] - a[j]
        length = float(np.hypot(along[0], along[1]))
        if length < 1e-6:  # a still obstacle: straight away from it
            side = pos - a[j]
        else:
            u = along / length
            foot = a[j] + u * float(np.clip((pos - a[j]) @ u, 0.0, length))
            side = pos - foot
            if float(np.hypot(side[0], side[1])) < 1e-6:
                side = np.array([-u[1], u[0]])
        side = side / max(float(np.hypot(side[0], side[1])), 1e-9)
        base = a[j] if length < 1e-6 else foot
        out = base + side * (self.moving_radii_infl_m[j] + 2.0 * grid.half_diagonal_m)
        points = ctx.pos.copy()
        points[i] = out
        safe = is_safe(
            grid, self.known, points, ctx.moving_ne_m, self.moving_radii_infl_m, ctx.moving_visible
        )[i]
        off_corridors = self._moving_clearance(points, ctx)[i] > 0.0
        return out if safe and off_corridors else super()._nearest_free(i, ctx)

    def capture_setpoints(
        self,
        ctx: TickContext,
        capture: np.ndarray,
        speed_m_s: np.ndarray,
        setpoint_ne_m: np.ndarray,
        vel_ff_ne_m_s: np.ndarray,
    ) -> np.ndarray:
        """Straight at the goal on the arrival profile."""
        p = self.params
        d = ctx.dist_goal
        u = (self.goals_ne_m - ctx.pos) / np.maximum(d, 1e-9)[:, None]
        v = np.minimum(_arrival_profile(d, norm(ctx.vel)), p.cruise_speed_m_s)
        step = np.minimum(v * p.planner_period_s, d)
        setpoint_ne_m[capture] = (ctx.pos + step[:, None] * u)[capture]
        vel_ff_ne_m_s[capture] = (v[:, None] * u)[capture]
        return np.where(capture, v, speed_m_s)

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


def _arrival_profile(dist_m: np.ndarray, speed_m_s: np.ndarray) -> np.ndarray:
    """Speed cap (m/s) at ``dist_m`` from the goal: braking at ``GOAL_BRAKE_ACCEL_M_S2`` down to
    ``ARRIVAL_SPEED_M_S`` at ``ARRIVAL_RADIUS_M`` (``GOAL_LAG_S`` of flight early), then in
    proportion to the distance."""
    room = np.maximum(dist_m - ARRIVAL_RADIUS_M - speed_m_s * GOAL_LAG_S, 0.0)
    outer = np.sqrt(ARRIVAL_SPEED_M_S**2 + 2.0 * GOAL_BRAKE_ACCEL_M_S2 * room)
    inner = ARRIVAL_SPEED_M_S * np.minimum(dist_m / ARRIVAL_RADIUS_M, 1.0)
    return np.where(dist_m > ARRIVAL_RADIUS_M, outer, inner)


# Window index of the offset (d_north + 1, d_east + 1), matching window.WINDOW_OFFSETS.
_WINDOW_INDEX = np.array([[5, 4, 3], [6, 8, 2], [7, 0, 1]], dtype=np.intp)

"""The pipeline shared by the grid algorithms, behind the planner contract (``contract.py``).

Beside it: the contract and the shared parameters (``contract.py``), one tick's window geometry
and :class:`TickContext` (``window.py``), the potential terms a method composes (``terms.py``).

Pipeline of one tick (vectorised over vehicles; cost independent of the map size):

1. *Sensing*: each vehicle adds the static obstacles within its sensor range to its known map
   (``grid.KnownMaps``) and sees the moving obstacles within range.
2. *Cell decomposition*: the 3 x 3 cells around the vehicle's cell are evaluated with the method's
   potential (:meth:`GridPotentialPlanner.window_potential`); occupied, off-map and moving-obstacle
   cells are impassable (for ``corridor_horizon_s > 0`` also the cells a moving obstacle will sweep
   over that horizon). Go-to-goal picks the smallest value (paper sec. II.C, "searching for the
   smallest value of the grid"); if the vehicle's own cell is the smallest (ties included) it holds
   there; if every cell is impassable it heads for the nearest free cell.
3. *Method hook* (:meth:`GridPotentialPlanner.adjust_targets`): e.g. FCDAPF's escape from a local
   minimum.
4. *Fuzzy navigation* (``fuzzy.py``): distance to goal, clearance and heading error to the chosen
   cell give the speed (the paper's reference grid spacing) and the heading correction. The speed is
   also capped at ``sqrt(2 a d)`` (``brake_accel_m_s2``, ``d`` = clearance less one period of
   flight, or distance to goal) so the vehicle can always stop before an obstacle (hook
   :meth:`GridPotentialPlanner.commanded_speed`).
5. *Setpoint*: next position = position + speed * period along the commanded heading, velocity
   feed-forward = speed along it, yaw = that heading. If the smoothed heading would put the setpoint
   in a blocked cell, the heading snaps to the chosen cell's direction (and if the vehicle has
   drifted into a mixed cell so that even that step stays blocked, the setpoint is the chosen cell's
   centre). Within ``capture_radius_m`` of its goal the vehicle is sent to the goal itself (hook
   :meth:`GridPotentialPlanner.capture_setpoints`).
6. *Safety* (``safety.py``): the final check that no setpoint is off the map, in a known occupied
   cell or inside a moving obstacle.

Adding a method: subclass :class:`GridPotentialPlanner`, set ``name``, implement
``window_potential`` (and optionally ``adjust_targets``, ``commanded_speed``,
``capture_setpoints``, ``on_known_map_changed``), and decorate
the class with ``@register`` (see ``registry.py``); ``fcd.py`` is the smallest example.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.algorithms.contract import (
    AT_GOAL,
    EN_ROUTE,
    ESCAPING,
    LOCAL_MINIMUM,
    PlannerParams,
    PlanOutput,
)
from fcdapf_mav.planner.algorithms.terms import PotentialTerms
from fcdapf_mav.planner.algorithms.window import (
    CENTRE,
    WINDOW_OFFSETS,
    TickContext,
    neighbours,
)
from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.fuzzy import FuzzySurface, default_surface
from fcdapf_mav.planner.geometry import (
    bearing,
    clamp,
    norm,
    segment_distance,
    unit_from_bearing,
    wrap_angle,
)
from fcdapf_mav.planner.grid import KnownMaps, World
from fcdapf_mav.planner.safety import enforce_safe_setpoints, is_safe

_PROBE_M = 0.5
"""Length of the probe step that decides whether a move approaches an obstacle (m)."""
_TIE_M = 1e-6
"""A neighbour must be lower than the vehicle's own cell by this much attraction (m) to be taken."""


class GridPotentialPlanner(PotentialTerms, ABC):
    """Fuzzy + cell decomposition go-to-goal with a method-specific potential (see module doc)."""

    name: ClassVar[str] = ""
    corridor_horizon_s: ClassVar[float] = 0.0
    """A visible moving obstacle blocks the cells its inflated disc sweeps over this horizon (s),
    at its estimated velocity; 0 = only its current footprint (the paper's reading)."""

    def __init__(
        self,
        world: World,
        goals_ne_m: np.ndarray,
        params: PlannerParams | None = None,
        *,
        k_att: np.ndarray | None = None,
        k_vehicle: np.ndarray | None = None,
        surface: FuzzySurface | None = None,
    ) -> None:
        self.world = world
        self.params = params or PlannerParams()
        goals = self._check_goals(goals_ne_m)
        self.n = goals.shape[0]
        pp = self.params.potential
        self.k_att = self._per_vehicle("k_att", k_att, pp.k_att)
        self.k_vehicle = self._per_vehicle("k_vehicle", k_vehicle, pp.k_vehicle)
        # one row per vehicle, as the repulsion kernel reads them (built once, not per tick)
        self.k_static = np.tile(world.static.k_repulsion(pp.k_obstacle), (self.n, 1))
        self.k_moving = np.tile(world.moving.k_repulsion(pp.k_moving), (self.n, 1))
        self.moving_radii_m = world.moving.radii_m
        self.moving_radii_infl_m = self.moving_radii_m + world.safety_radius_m
        self.surface = surface or default_surface()
        self.known = KnownMaps(world, self.n)
        self.goals_ne_m = goals
        self._psi = np.full(self.n, np.nan)
        self._yaw = np.full(self.n, np.nan)
        self._prev_moving: np.ndarray | None = None
        self._prev_t = -math.inf
        self.on_goals_changed()

    # ----------------------------------------------------------------------------- validation
    def _check_goals(self, goals_ne_m: np.ndarray) -> np.ndarray:
        goals = np.array(goals_ne_m, dtype=np.float64)
        if goals.ndim != 2 or goals.shape[1] != 2 or goals.shape[0] < 1:
            raise PlannerInputError("goals_ne_m", goals_ne_m, "an (N, 2) array with N >= 1")
        if not np.all(np.isfinite(goals)):
            raise PlannerInputError("goals_ne_m", goals_ne_m, "finite values")
        if not np.all(self.world.grid.contains(goals)):
            raise PlannerInputError("goals_ne_m", goals_ne_m, "every goal inside the map")
        return goals

    def _per_vehicle(self, name: str, value: np.ndarray | None, default: float) -> np.ndarray:
        if value is None:
            return np.full(self.n, default)
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (self.n,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
            raise PlannerInputError(name, value, f"({self.n},) finite values >= 0")
        return arr

    def _check_state(
        self, pos_ne_m: np.ndarray, vel_ne_m_s: np.ndarray, moving_ne_m: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pos = np.asarray(pos_ne_m, dtype=np.float64)
        vel = np.asarray(vel_ne_m_s, dtype=np.float64)
        if pos.shape != (self.n, 2) or not np.isfinite(pos).all():
            raise PlannerInputError("pos_ne_m", pos_ne_m, f"a finite ({self.n}, 2) array")
        if vel.shape != (self.n, 2) or not np.isfinite(vel).all():
            raise PlannerInputError("vel_ne_m_s", vel_ne_m_s, f"a finite ({self.n}, 2) array")
        m = len(self.world.moving)
        if moving_ne_m is None:
            moving = np.full((m, 2), np.nan)
        else:
            moving = np.asarray(moving_ne_m, dtype=np.float64)
            if moving.shape != (m, 2):
                raise PlannerInputError("moving_ne_m", moving_ne_m, f"an ({m}, 2) array or None")
        return pos, vel, moving

    # ----------------------------------------------------------------------------- public API
    def set_goals(self, goals_ne_m: np.ndarray) -> None:
        """Replace the goals ``(N, 2)`` (m); the number of vehicles cannot change."""
        goals = self._check_goals(goals_ne_m)
        if goals.shape[0] != self.n:
            raise PlannerInputError("goals_ne_m", goals_ne_m, f"({self.n}, 2) goals")
        self.goals_ne_m = goals
        self.on_goals_changed()

    def tick(
        self,
        t_s: float,
        pos_ne_m: np.ndarray,
        vel_ne_m_s: np.ndarray,
        moving_ne_m: np.ndarray | None = None,
    ) -> PlanOutput:
        """Plan one tick; see :class:`PlanningAlgorithm` for the arguments and the module doc."""
        if not math.isfinite(t_s):
            raise PlannerInputError("t_s", t_s, "a finite time (s)")
        pos, vel, moving = self._check_state(pos_ne_m, vel_ne_m_s, moving_ne_m)
        p = self.params
        grid = self.world.grid
        changed = self.known.update(pos)
        if changed.any():
            self.on_known_map_changed(changed)
        ctx = self._context(t_s, pos, vel, moving)
        u = self.window_potential(ctx)
        u = np.where(ctx.blocked, np.inf, u)
        # Move only to a strictly lower cell: on a tie the vehicle holds (no two-cell dithering).
        u[:, CENTRE] -= _TIE_M * self.params.potential.k_att / self.params.potential.length_scale_m
        ctx.window_u = u
        k_best = np.argmin(u, axis=1)
        rows = np.arange(self.n)
        target = ctx.centres[rows, k_best].copy()
        none_free = ~np.isfinite(u[rows, k_best])
        if none_free.any():
            # Inside a blocked region (overrun by a moving obstacle's corridor, or drifted into
            # an obstacle): head for the nearest free cell outside it.
            for i in np.flatnonzero(none_free):
                target[i] = self._nearest_free(i, ctx)
        status = np.where(k_best == CENTRE, LOCAL_MINIMUM, EN_ROUTE)
        status = status.astype(np.int8)
        target, status = self.adjust_targets(ctx, target, status)

        # Fuzzy navigation toward the chosen cell.
        desired = target - pos
        desired_norm = norm(desired)
        desired_bearing = np.where(desired_norm > 1e-9, bearing(desired), self._psi)
        first = np.isnan(self._psi)
        goal_bearing = bearing(self.goals_ne_m - pos)
        self._psi = np.where(
            first, np.where(np.isnan(desired_bearing), goal_bearing, desired_bearing), self._psi
        )
        desired_bearing = np.where(np.isnan(desired_bearing), self._psi, desired_bearing)
        err = wrap_angle(desired_bearing - self._psi)
        toward = unit_from_bearing(desired_bearing)
        speed, turn = self.commanded_speed(ctx, toward, self._clearance(ctx, toward), err)
        psi = wrap_angle(self._psi + turn)
        speed = np.where(status == ESCAPING, np.minimum(speed, p.escape_speed_m_s), speed)
        step = (speed * p.planner_period_s)[:, None]
        sp = pos + step * unit_from_bearing(psi)
        # A smoothed heading that would put the setpoint in a blocked cell snaps to the chosen cell.
        unsafe = ~is_safe(
            grid, self.known, sp, ctx.moving_ne_m, self.moving_radii_infl_m, ctx.moving_visible
        )
        psi = np.where(unsafe, desired_bearing, psi)
        direction = unit_from_bearing(psi)
        sp = np.where(unsafe[:, None], pos + step * direction, sp)
        # From a mixed cell a short step may stay in it: aim at the chosen cell's centre itself.
        unsafe &= ~is_safe(
            grid, self.known, sp, ctx.moving_ne_m, self.moving_radii_infl_m, ctx.moving_visible
        )
        sp[unsafe] = target[unsafe]
        vff = speed[:, None] * direction

        hold = status == LOCAL_MINIMUM
        sp[hold] = target[hold]
        vff[hold] = 0.0
        speed = np.where(hold, 0.0, speed)

        goal_clear = self._moving_clearance(self.goals_ne_m, ctx) > p.moving_capture_margin_m
        capture = (ctx.dist_goal <= p.capture_radius_m) & goal_clear
        speed = self.capture_setpoints(ctx, capture, speed, sp, vff)
        status[capture] = AT_GOAL

        safe_sp, overridden = enforce_safe_setpoints(
            grid,
            self.known,
            sp,
            target,
            pos,
            ctx.moving_ne_m,
            self.moving_radii_infl_m,
            ctx.moving_visible,
        )
        vff[overridden] = 0.0
        self._psi = psi
        yaw = np.where(np.isnan(self._yaw), goal_bearing, self._yaw)
        yaw = np.where(speed > p.yaw_hold_speed_m_s, psi, yaw)
        self._yaw = yaw
        setpoint = np.empty((self.n, 3))
        setpoint[:, :2] = safe_sp
        setpoint[:, 2] = -self.world.altitude_m
        vel_ff = np.zeros((self.n, 3))
        vel_ff[:, :2] = vff
        return PlanOutput(
            t_s=float(t_s),
            setpoint_ned_m=setpoint,
            vel_ff_ned_m_s=vel_ff,
            yaw_rad=yaw.copy(),
            status=status,
            overridden=overridden,
            goal_ne_m=self.goals_ne_m.copy(),
        )

    # ----------------------------------------------------------------------------- internals
    def _context(
        self, t_s: float, pos: np.ndarray, vel: np.ndarray, moving: np.ndarray
    ) -> TickContext:
        p = self.params
        world = self.world
        grid = world.grid
        nb, nb_mask = neighbours(pos, p.max_neighbours, p.neighbour_radius_m)
        cell, cells, centres, blocked, nb_dist, dist_goal = kernels.window_geometry(
            pos,
            grid.origin,
            float(grid.cell_m),
            WINDOW_OFFSETS,
            self.known.stack,
            self.known.set_id,
            nb,
            self.goals_ne_m,
        )
        m = moving.shape[0]
        if m:
            seen = np.isfinite(moving).all(axis=1)
            mov = np.where(seen[:, None], moving, 0.0)
            moving_vel = np.zeros((m, 2))
            if self._prev_moving is not None and t_s > self._prev_t:
                # seen now and at the previous tick: finite both times (the rest is not used)
                both = seen & np.isfinite(self._prev_moving).all(axis=1)
                with np.errstate(invalid="ignore"):
                    est = (mov - self._prev_moving) / (t_s - self._prev_t)
                moving_vel[both] = est[both]
            self._prev_moving, self._prev_t = moving.copy(), t_s
            # visibility, the window cells' distance to the inflated discs, the corridors the
            # obstacles sweep over corridor_horizon_s, and the cells those corridors cover
            visible, moving_sd, moving_end, covered = kernels.moving_window(
                pos,
                centres,
                mov,
                seen,
                moving_vel,
                self.moving_radii_m,
                self.moving_radii_infl_m,
                world.sensor_range_m,
                self.corridor_horizon_s,
                grid.half_diagonal_m,
            )
            blocked = blocked | covered
            moving = mov
        else:
            visible = np.zeros((self.n, 0), dtype=bool)
            moving_sd = np.zeros((self.n, cells.shape[1], 0))
            moving_vel = np.zeros((0, 2))
            moving_end = np.zeros((0, 2))
        return TickContext(
            t_s=t_s,
            pos=pos,
            vel=vel,
            cell=cell,
            cells=cells,
            centres=centres,
            blocked=blocked,
            moving_ne_m=moving,
            moving_visible=visible,
            moving_sd=moving_sd,
            moving_vel_ne_m_s=moving_vel,
            moving_end_ne_m=moving_end,
            nb=nb,
            nb_mask=nb_mask,
            nb_dist=nb_dist,
            dist_goal=dist_goal,
        )

    def _moving_clearance(self, points: np.ndarray, ctx: TickContext) -> np.ndarray:
        """Distance ``(N,)`` from each vehicle's point to the visible moving obstacles' inflated
        corridors (the disc swept over ``corridor_horizon_s``; the disc itself if 0) (m)."""
        if ctx.moving_ne_m.shape[0] == 0:
            return np.full(points.shape[0], np.inf)
        d = segment_distance(points, ctx.moving_ne_m, ctx.moving_end_ne_m)
        d = d - self.moving_radii_infl_m
        return np.where(ctx.moving_visible, d, np.inf).min(axis=1)

    def _clearance(
        self, ctx: TickContext, direction: np.ndarray, static: bool = True
    ) -> np.ndarray:
        """Fuzzy clearance input ``(N,)`` (m) for vehicles about to move along ``direction (N, 2)``.

        The distance to the nearest known inflated static obstacle, visible inflated moving obstacle
        or other vehicle (beyond ``min_separation_m``) *that the vehicle's own move approaches*: a
        short step (``_PROBE_M``) along ``direction`` brings it closer to where the thing will be
        after that step (moving things advanced at their velocities, the step flown at cruise
        speed). Things beside or behind do not slow the vehicle, so it flees a moving obstacle at
        full speed instead of braking in front of it, and flies along a wall; 1e9 if nothing is
        approached. ``static=False`` leaves the static obstacles out.
        """
        p = self.params
        probe = ctx.pos + _PROBE_M * direction
        if static and len(self.world.static):
            sd0, sd1 = self.world.static.signed_distance(np.stack([ctx.pos, probe]))
        else:
            sd0 = sd1 = np.zeros((self.n, 0))
        return kernels.approach_clearance(
            ctx.pos,
            probe,
            sd0,
            sd1,
            self.known.known,
            self.world.safety_radius_m,
            np.ascontiguousarray(ctx.moving_ne_m, dtype=np.float64).reshape(-1, 2),
            np.ascontiguousarray(ctx.moving_vel_ne_m_s, dtype=np.float64).reshape(-1, 2),
            self.moving_radii_infl_m,
            np.ascontiguousarray(ctx.moving_visible, dtype=np.bool_).reshape(self.n, -1),
            ctx.vel,
            np.ascontiguousarray(ctx.nb, dtype=np.intp).reshape(self.n, -1),
            np.ascontiguousarray(ctx.nb_mask, dtype=np.bool_).reshape(self.n, -1),
            p.min_separation_m,
            _PROBE_M / p.cruise_speed_m_s,
        )

    def _nearest_free(self, i: int, ctx: TickContext) -> np.ndarray:
        """Centre ``(2,)`` of the free cell nearest to vehicle ``i`` (known static obstacles and
        visible moving corridors), searched in growing squares; the position itself if none."""
        grid = self.world.grid
        occ = self.known.occupancy(i)
        c = ctx.cell[i]
        radius = 2
        while True:
            lo = np.maximum(c - radius, 0)
            hi = np.minimum(c + radius + 1, grid.shape)
            ii, jj = np.meshgrid(np.arange(lo[0], hi[0]), np.arange(lo[1], hi[1]), indexing="ij")
            centres = grid.centre_of(np.stack([ii, jj], axis=-1))[~occ[ii, jj]]
            if centres.size and ctx.moving_ne_m.shape[0]:
                d = segment_distance(centres, ctx.moving_ne_m, ctx.moving_end_ne_m)
                d = d - self.moving_radii_infl_m
                d = np.where(ctx.moving_visible[i], d, np.inf).min(axis=1)
                centres = centres[d >= grid.half_diagonal_m]
            if centres.size:
                return centres[np.argmin(norm(centres - ctx.pos[i]))]
            if np.all(lo == 0) and np.all(hi == grid.shape):
                return ctx.pos[i].copy()
            radius = radius * 2 + 1

    def commanded_speed(
        self,
        ctx: TickContext,
        direction: np.ndarray,
        clearance_m: np.ndarray,
        heading_error_rad: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Hook: ``(speed_m_s (N,), turn_rad (N,))`` toward the chosen cell, which lies along the
        unit vectors ``direction (N, 2)``; ``clearance_m`` is :meth:`_clearance` along them.

        Default (the paper's fuzzy navigation, step 4 of the module doc): the fuzzy speed fraction
        of distance to goal, approached clearance and heading error times the cruise speed, capped
        at ``sqrt(2 a d)`` (``brake_accel_m_s2``; ``d`` = the clearance less one period of flight
        at the current speed, or the distance to goal if smaller), and the fuzzy heading correction.
        """
        p = self.params
        speed_frac, turn = self.surface.lookup(ctx.dist_goal, clearance_m, heading_error_rad)
        reaction = norm(ctx.vel) * p.planner_period_s
        room = np.maximum(np.minimum(clearance_m - reaction, ctx.dist_goal), 0.0)
        brake = np.sqrt(2.0 * p.brake_accel_m_s2 * room)
        return np.minimum(clamp(speed_frac, 0.0, 1.0) * p.cruise_speed_m_s, brake), turn

    def capture_setpoints(
        self,
        ctx: TickContext,
        capture: np.ndarray,
        speed_m_s: np.ndarray,
        setpoint_ne_m: np.ndarray,
        vel_ff_ne_m_s: np.ndarray,
    ) -> np.ndarray:
        """Hook: set the setpoints ``(N, 2)`` and velocity feed-forwards ``(N, 2)`` (in place) of
        the vehicles ``capture (N,)`` that are within the capture radius of their goal; returns
        the commanded speeds ``(N,)``.

        Default: the goal itself, no feed-forward, speed 0 (the position loop brings the vehicle
        in).
        """
        setpoint_ne_m[capture] = self.goals_ne_m[capture]
        vel_ff_ne_m_s[capture] = 0.0
        return np.where(capture, 0.0, speed_m_s)

    @abstractmethod
    def window_potential(self, ctx: TickContext) -> np.ndarray:
        """Potential ``(N, K)`` of each vehicle at its window cells (before masking)."""

    def adjust_targets(
        self, ctx: TickContext, target_ne_m: np.ndarray, status: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Hook: change the chosen targets ``(N, 2)`` and statuses ``(N,)``; default: unchanged."""
        return target_ne_m, status

    def on_known_map_changed(self, changed: np.ndarray) -> None:
        """Hook: the known maps of vehicles ``changed (N,) bool`` gained obstacles."""

    def on_goals_changed(self) -> None:
        """Hook: :attr:`goals_ne_m` was (re)set."""

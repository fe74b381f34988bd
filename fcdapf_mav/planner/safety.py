"""Final safety check of every setpoint: inside the map, in a known-free cell, outside moving
obstacles.

The check runs after the algorithm, so no algorithm (nor a bug in one) can send a vehicle into a
known obstacle. For each vehicle the first candidate that passes is used:

1. the algorithm's setpoint, clipped into the map;
2. the centre of the cell the algorithm chose (free of static obstacles by construction);
3. the algorithm's setpoint pushed radially out of the moving obstacle it violates;
4. the free cell centre nearest to the algorithm's setpoint within a growing square window around
   the vehicle (5 x 5, 11 x 11, ... , the whole map).

If no cell of the whole map passes, :class:`NoSafeSetpointError` is raised. "Free" means free in
that vehicle's *known* occupancy (inflated, mixed cells occupied) and outside the inflated disc of
every moving obstacle the vehicle currently sees.
"""

from __future__ import annotations

import numpy as np

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.errors import NoSafeSetpointError
from fcdapf_mav.planner.geometry import clamp
from fcdapf_mav.planner.grid import GridMap, KnownMaps

_EDGE_MARGIN_CELLS = 1e-3


def is_safe(
    grid: GridMap,
    known: KnownMaps,
    points: np.ndarray,
    moving_ne_m: np.ndarray,
    radii_infl_m: np.ndarray,
    visible: np.ndarray,
) -> np.ndarray:
    """``(N,)`` bool: point ``i`` is on the map, in a cell vehicle ``i`` knows free, off moving
    discs."""
    return kernels.safe_points(
        np.ascontiguousarray(points, dtype=np.float64),
        grid.origin,
        float(grid.cell_m),
        known.stack,
        known.set_id,
        np.ascontiguousarray(moving_ne_m, dtype=np.float64).reshape(-1, 2),
        np.ascontiguousarray(radii_infl_m, dtype=np.float64).reshape(-1),
        np.ascontiguousarray(visible, dtype=np.bool_).reshape(points.shape[0], -1),
    )


def enforce_safe_setpoints(
    grid: GridMap,
    known: KnownMaps,
    proposed_ne_m: np.ndarray,
    fallback_ne_m: np.ndarray,
    pos_ne_m: np.ndarray,
    moving_ne_m: np.ndarray,
    radii_infl_m: np.ndarray,
    visible: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(setpoints (N, 2), overridden (N,) bool)`` following the candidate order above.

    ``proposed_ne_m``, ``fallback_ne_m``, ``pos_ne_m``: ``(N, 2)`` (m); ``moving_ne_m (Mm, 2)``,
    ``radii_infl_m (Mm,)`` inflated radii, ``visible (N, Mm)`` bool.
    """
    margin = _EDGE_MARGIN_CELLS * grid.cell_m
    sp = grid.clip(proposed_ne_m, margin)
    clipped = (sp != proposed_ne_m).any(axis=1)

    def check(points: np.ndarray) -> np.ndarray:
        return is_safe(grid, known, points, moving_ne_m, radii_infl_m, visible)

    ok = check(sp)
    overridden = ~ok | clipped
    if ok.all():
        return sp, overridden
    cand = grid.clip(fallback_ne_m, margin)
    use = ~ok & check(cand)
    sp[use] = cand[use]
    ok |= use
    if not ok.all() and moving_ne_m.shape[0]:
        diff = sp[:, None, :] - moving_ne_m[None]
        dist = np.linalg.norm(diff, axis=-1)
        viol = np.where(visible, radii_infl_m - dist, -np.inf)
        worst = np.argmax(viol, axis=1)
        rows = np.arange(sp.shape[0])
        d = diff[rows, worst]
        n = np.linalg.norm(d, axis=1, keepdims=True)
        unit = np.where(n > 1e-9, d / np.maximum(n, 1e-9), np.array([1.0, 0.0]))
        pushed = moving_ne_m[worst] + unit * (radii_infl_m[worst][:, None] * (1 + 1e-9) + 1e-6)
        pushed = grid.clip(pushed, margin)
        use = ~ok & (viol[rows, worst] > 0.0) & check(pushed)
        sp[use] = pushed[use]
        ok |= use
    for i in np.flatnonzero(~ok):
        sp[i] = _nearest_safe_cell(
            grid, known, i, pos_ne_m[i], sp[i], moving_ne_m, radii_infl_m, visible
        )
    return sp, overridden


def _nearest_safe_cell(
    grid: GridMap,
    known: KnownMaps,
    i: int,
    pos: np.ndarray,
    target: np.ndarray,
    moving_ne_m: np.ndarray,
    radii_infl_m: np.ndarray,
    visible: np.ndarray,
) -> np.ndarray:
    c = clamp(grid.cell_of(pos), 0, np.array(grid.shape) - 1)
    occ = known.occupancy(i)
    radius = 2
    while True:
        lo = np.maximum(c - radius, 0)
        hi = np.minimum(c + radius + 1, grid.shape)
        ii, jj = np.meshgrid(np.arange(lo[0], hi[0]), np.arange(lo[1], hi[1]), indexing="ij")
        free = ~occ[ii, jj]
        centres = grid.centre_of(np.stack([ii, jj], axis=-1))[free]
        if centres.size and moving_ne_m.shape[0]:
            d = np.linalg.norm(centres[:, None, :] - moving_ne_m[None], axis=-1) - radii_infl_m
            centres = centres[np.where(visible[i], d, np.inf).min(axis=1) >= 0.0]
        if centres.size:
            return centres[np.argmin(np.linalg.norm(centres - target, axis=1))].copy()
        if np.all(lo == 0) and np.all(hi == grid.shape):
            raise NoSafeSetpointError(i, pos)
        radius = radius * 2 + 1

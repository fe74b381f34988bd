"""One tick's window geometry: the 3 x 3 cells around each vehicle, and the arrays computed once per
tick that every method hook reads (:class:`TickContext`), with each vehicle's repelling neighbours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from fcdapf_mav.planner import kernels

# The 3 x 3 window: index k = 0..7 is the neighbour at bearing k * 45 deg (N, NE, E, SE, S, SW, W,
# NW), index 8 is the vehicle's own cell. Offsets are (d_north, d_east) in cells.
WINDOW_OFFSETS = np.array(
    [[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [0, 0]], dtype=np.intp
)
CENTRE = 8
KDTREE_MIN_VEHICLES = 65
"""From this fleet size on, neighbours are found with a k-d tree instead of a distance matrix."""


@dataclass(eq=False)
class TickContext:
    """Arrays computed once per tick and shared by the hooks (shapes with N vehicles, K = 9
    cells)."""

    t_s: float
    pos: np.ndarray
    """(N, 2) positions (m)."""
    vel: np.ndarray
    """(N, 2) velocities (m/s)."""
    cell: np.ndarray
    """(N, 2) cell of each vehicle (clipped into the map)."""
    cells: np.ndarray
    """(N, K, 2) window cells."""
    centres: np.ndarray
    """(N, K, 2) window cell centres (m)."""
    blocked: np.ndarray
    """(N, K) bool: off-map, known occupied or inside a visible inflated moving obstacle."""
    moving_ne_m: np.ndarray
    """(Mm, 2) observed moving obstacle positions (m)."""
    moving_visible: np.ndarray
    """(N, Mm) bool."""
    moving_sd: np.ndarray
    """(N, K, Mm) signed distance of window centres to the inflated moving discs (m)."""
    moving_vel_ne_m_s: np.ndarray
    """(Mm, 2) moving-obstacle velocities estimated from the last two ticks (m/s)."""
    moving_end_ne_m: np.ndarray
    """(Mm, 2) predicted positions after ``corridor_horizon_s`` (m)."""
    nb: np.ndarray
    """(N, J) indices of each vehicle's repelling neighbours."""
    nb_mask: np.ndarray
    """(N, J) bool: neighbour slot used."""
    nb_dist: np.ndarray
    """(N, K, J) distance from window centres to those neighbours (m)."""
    dist_goal: np.ndarray
    """(N,) distance to goal (m)."""
    window_u: np.ndarray | None = None
    """(N, K) the method's potential at the window cells, ``inf`` where blocked (set after step
    2)."""


def neighbours(
    pos_ne_m: np.ndarray, k_max: int, radius_m: float, use_tree: bool | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k_max`` nearest other vehicles within ``radius_m`` of each vehicle.

    Returns ``(idx (N, J), mask (N, J))`` with ``J = min(N - 1, k_max)``, nearest first. A distance
    matrix is used for small fleets, a k-d tree (``O(N log N)``) from :data:`KDTREE_MIN_VEHICLES`.
    """
    n = pos_ne_m.shape[0]
    j = min(n - 1, k_max)
    if j <= 0:
        return np.zeros((n, 0), dtype=np.intp), np.zeros((n, 0), dtype=bool)
    if use_tree is None:
        use_tree = n >= KDTREE_MIN_VEHICLES
    if not use_tree:
        return kernels.nearest_neighbours(
            np.ascontiguousarray(pos_ne_m, dtype=np.float64), j, radius_m
        )
    rows = np.arange(n)[:, None]
    tree = cKDTree(pos_ne_m)
    ub = radius_m * (1 + 1e-12) if math.isfinite(radius_m) else np.inf
    d, idx = tree.query(pos_ne_m, k=j + 1, distance_upper_bound=ub)
    idx = np.asarray(idx).reshape(n, j + 1)
    d = np.asarray(d).reshape(n, j + 1)
    is_self = idx == rows
    # Move the vehicle itself to the end of its row, keeping the others nearest first.
    order = np.argsort(is_self, axis=1, kind="stable")[:, :j]
    idx = idx[rows, order]
    d = d[rows, order]
    mask = np.isfinite(d) & (idx < n)
    return np.where(mask, idx, 0), mask

"""Geodesic (wavefront) distance on the cell grid: Dijkstra from a goal through free cells.

Moves go to the 16 neighbours ``(1, 0)``, ``(1, 1)``, ``(1, 2)``, ``(2, 1)`` and their mirror
images, costing their Euclidean length; a move needs every cell its segment crosses free (for a
diagonal the two orthogonal cells, for a knight move the two cells beside it), so a path never cuts
the corner of an occupied cell. 16 neighbours bring the metric within 2.7 % of the Euclidean one (8
neighbours: 8.2 %), which keeps the descent close to straight lines in the open. The field has
exactly one local minimum, the goal, on the goal's free component (every other reachable cell has a
lower 16-neighbour on its shortest path, and the 8-neighbour descent of the planner follows it up to
the 2.7 %), which is why ``fcdapf_geo`` cannot be trapped by static obstacles. Unreachable cells are
``inf``.

Implemented as a compiled binary-heap Dijkstra (numba); about 0.1 s for a 1000 x 1000 grid.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
from scipy.ndimage import distance_transform_edt

from fcdapf_mav.planner.errors import PlannerInputError


def _moves() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """16 moves ``(di, dj)``, their lengths in cells and the 0-2 cells each crosses (``(16, 2,
    2)``)."""
    moves, via = [], []
    for di, dj in [(1, 0), (0, 1), (1, 1), (1, 2), (2, 1)]:
        for si in (1, -1):
            for sj in (1, -1):
                m = (si * di, sj * dj)
                if m in moves:
                    continue
                moves.append(m)
                a, b = m
                if abs(a) == 1 and abs(b) == 1:
                    via.append([(a, 0), (0, b)])
                elif abs(a) == 1 and abs(b) == 2:
                    via.append([(0, b // 2), (a, b // 2)])
                elif abs(a) == 2 and abs(b) == 1:
                    via.append([(a // 2, 0), (a // 2, b)])
                else:
                    via.append([(0, 0), (0, 0)])
    mv = np.array(moves, dtype=np.int64)
    return mv, np.hypot(mv[:, 0], mv[:, 1]), np.array(via, dtype=np.int64)


_MOVES, _LENGTHS, _VIA = _moves()


@njit(cache=True)
def _dijkstra(
    free: np.ndarray,
    cost: np.ndarray,
    si: int,
    sj: int,
    cell_m: float,
    moves: np.ndarray,
    lengths: np.ndarray,
    via: np.ndarray,
) -> np.ndarray:  # pragma: no cover - compiled
    h, w = free.shape
    dist = np.full((h, w), np.inf)
    done = np.zeros((h, w), dtype=np.bool_)
    dist[si, sj] = 0.0
    heap = [(0.0, si * w + sj)]
    while len(heap) > 0:
        d, flat = heapq.heappop(heap)
        i = flat // w
        j = flat - i * w
        if done[i, j]:
            continue
        done[i, j] = True
        for k in range(moves.shape[0]):
            ni = i + moves[k, 0]
            nj = j + moves[k, 1]
            if ni < 0 or ni >= h or nj < 0 or nj >= w or not free[ni, nj] or done[ni, nj]:
                continue
            ok = True
            for v in range(2):
                if not free[i + via[k, v, 0], j + via[k, v, 1]]:
                    ok = False
            if not ok:
                continue
            nd = d + lengths[k] * cell_m * 0.5 * (cost[i, j] + cost[ni, nj])
            if nd < dist[ni, nj]:
                dist[ni, nj] = nd
                heapq.heappush(heap, (nd, ni * w + nj))
    return dist


def clearance_cost(free: np.ndarray, cell_m: float, radius_m: float, weight: float) -> np.ndarray:
    """Per-cell cost multiplier ``1 + weight * max(0, 1 - d / radius_m)`` ``(n_north, n_east)``.

    ``d`` is the distance (m) from the cell centre to the nearest occupied cell centre (Euclidean
    distance transform). A path then prefers to stay ``radius_m`` away from obstacles where it can,
    and the field keeps its single minimum (it is still a shortest-path distance).
    """
    if weight <= 0.0 or radius_m <= 0.0 or free.all():
        return np.ones(free.shape)
    d = distance_transform_edt(free) * cell_m
    return 1.0 + weight * np.clip(1.0 - d / radius_m, 0.0, 1.0)


def geodesic_distance(
    free: np.ndarray,
    goal_cell: tuple[int, int],
    cell_m: float,
    cost: np.ndarray | None = None,
) -> np.ndarray:
    """Shortest 16-neighbour path cost (m) from every cell to ``goal_cell`` through ``free`` cells.

    ``free (n_north, n_east)`` bool; ``goal_cell`` (i, j) is the source (used even if not free);
    ``cost`` an optional per-cell multiplier ``>= 1`` (a move costs its length times the mean of the
    two cells' multipliers; default 1 = true path length). Returns ``(n_north, n_east)`` float64,
    ``inf`` where unreachable.
    """
    free = np.ascontiguousarray(free, dtype=np.bool_)
    cost = np.ones(free.shape) if cost is None else np.ascontiguousarray(cost, dtype=np.float64)
    if cost.shape != free.shape or not np.all(np.isfinite(cost)) or np.any(cost < 1.0):
        raise PlannerInputError("cost", "<array>", f"a finite {free.shape} array of values >= 1")
    i, j = int(goal_cell[0]), int(goal_cell[1])
    if not (0 <= i < free.shape[0] and 0 <= j < free.shape[1]):
        raise PlannerInputError("goal_cell", goal_cell, f"a cell index inside {free.shape}")
    if not (math.isfinite(cell_m) and cell_m > 0.0):
        raise PlannerInputError("cell_m", cell_m, "a finite number > 0")
    return _dijkstra(free, cost, i, j, float(cell_m), _MOVES, _LENGTHS, _VIA)

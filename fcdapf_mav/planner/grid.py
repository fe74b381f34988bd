"""Approximate cell decomposition of the flight plane (paper sec. II.C) and per-vehicle known maps.

Frames and units
----------------
Everything is local NED, metres: ``north`` first, ``east`` second. The grid ``GridMap`` covers the
rectangle ``origin + [0, n_north * cell_m] x [0, n_east * cell_m]``; cell ``(i, j)`` (``i`` along
north, ``j`` along east) is the square whose south-west corner is ``origin + (i, j) * cell_m`` and
whose centre is ``origin + (i + 0.5, j + 0.5) * cell_m``. Arrays over the map have shape ``(n_north,
n_east)``, so ``imshow(..., origin="lower")`` draws east to the right and north up, like the paper's
figures.

The paper's map coordinates ``(x, y)`` in cells are converted at the edge by :class:`PaperFrame`:
paper ``x`` is east, paper ``y`` is north, and one paper cell is ``m_per_cell`` metres (default 1 m,
so the paper's 100 x 100 map is 100 m x 100 m).

Occupancy
---------
A static obstacle inflated by the safety radius marks every cell it touches as occupied: a cell is
free only if its whole square lies outside the inflated obstacle (``signed distance of the centre >=
half the cell diagonal``). Mixed cells are therefore occupied, the classic conservative reading of
approximate cell decomposition, and a free cell is safe everywhere inside it.

Unknown area
------------
Each vehicle knows only the static obstacles it has sensed: obstacle ``j`` becomes known to vehicle
``i`` (for good) once the vehicle is within ``sensor_range_m`` of its surface. ``inf`` is the
paper's global view (every obstacle known from the start). Vehicles with the same known set share
one occupancy layer.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.geometry import clamp
from fcdapf_mav.planner.obstacles import MovingObstacleSet, ObstacleSet


@dataclass(frozen=True)
class GridMap:
    """A regular grid of square cells over the flight plane (local NED, metres)."""

    n_north: int
    """Number of cells along north."""
    n_east: int
    """Number of cells along east."""
    cell_m: float
    """Cell side (m)."""
    origin_ne_m: tuple[float, float] = (0.0, 0.0)
    """NED (north, east) of the south-west corner of cell (0, 0) (m)."""

    def __post_init__(self) -> None:
        for name in ("n_north", "n_east"):
            value = getattr(self, name)
            if not (isinstance(value, int | np.integer) and value >= 2):
                raise PlannerInputError(f"GridMap.{name}", value, "an int >= 2")
        if not (math.isfinite(self.cell_m) and self.cell_m > 0.0):
            raise PlannerInputError("GridMap.cell_m", self.cell_m, "a finite number > 0")
        o = np.asarray(self.origin_ne_m, dtype=np.float64)
        if o.shape != (2,) or not np.all(np.isfinite(o)):
            raise PlannerInputError("GridMap.origin_ne_m", self.origin_ne_m, "a finite (n, e) pair")

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_north, n_east)``."""
        return (int(self.n_north), int(self.n_east))

    @functools.cached_property
    def origin(self) -> np.ndarray:
        """Origin ``(2,)`` (m), read-only (built once: every tick reads it several times)."""
        o = np.array(self.origin_ne_m, dtype=np.float64)
        o.flags.writeable = False
        return o

    @functools.cached_property
    def size_ne_m(self) -> np.ndarray:
        """Extent ``(2,)`` of the map along north and east (m), read-only (built once)."""
        s = np.array([self.n_north, self.n_east], dtype=np.float64) * self.cell_m
        s.flags.writeable = False
        return s

    @property
    def half_diagonal_m(self) -> float:
        """Half the diagonal of one cell (m): the radius of the disc that contains a cell."""
        return self.cell_m * math.sqrt(0.5)

    def cell_of(self, points_ne_m: np.ndarray) -> np.ndarray:
        """Index ``(..., 2)`` (i_north, j_east) of the cell containing each point; may be
        off-map."""
        rel = (np.asarray(points_ne_m, dtype=np.float64) - self.origin) / self.cell_m
        return np.floor(rel).astype(np.intp)

    def centre_of(self, idx: np.ndarray) -> np.ndarray:
        """Centres ``(..., 2)`` (m) of cells ``idx (..., 2)``."""
        return self.origin + (np.asarray(idx, dtype=np.float64) + 0.5) * self.cell_m

    def in_bounds(self, idx: np.ndarray) -> np.ndarray:
        """True where cell ``idx (..., 2)`` is on the map."""
        idx = np.asarray(idx)
        return (
            (idx[..., 0] >= 0)
            & (idx[..., 0] < self.n_north)
            & (idx[..., 1] >= 0)
            & (idx[..., 1] < self.n_east)
        )

    def contains(self, points_ne_m: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """True where points ``(..., 2)`` lie inside the map shrunk by ``margin_m`` on every
        side."""
        rel = np.asarray(points_ne_m, dtype=np.float64) - self.origin
        size = self.size_ne_m
        return np.all((rel >= margin_m) & (rel <= size - margin_m), axis=-1)

    def clip(self, points_ne_m: np.ndarray, margin_m: float) -> np.ndarray:
        """Points ``(..., 2)`` clipped into the map shrunk by ``margin_m`` (m)."""
        lo = self.origin + margin_m
        hi = self.origin + self.size_ne_m - margin_m
        return clamp(points_ne_m, lo, hi)

    def centres(self) -> np.ndarray:
        """Centres of every cell, ``(n_north, n_east, 2)`` (m)."""
        i, j = np.meshgrid(np.arange(self.n_north), np.arange(self.n_east), indexing="ij")
        return self.centre_of(np.stack([i, j], axis=-1))


@dataclass(frozen=True)
class PaperFrame:
    """Conversion between the paper's map cells ``(x, y)`` and local NED ``(north, east)`` metres.

    Paper ``x`` is east and paper ``y`` is north; paper ``(0, 0)`` is at NED ``origin_ne_m``.
    """

    m_per_cell: float = 1.0
    origin_ne_m: tuple[float, float] = (0.0, 0.0)

    def to_ne(self, xy_cells: np.ndarray) -> np.ndarray:
        """Paper ``(..., 2)`` (x_cells, y_cells) -> NED ``(..., 2)`` (north_m, east_m)."""
        xy = np.asarray(xy_cells, dtype=np.float64)
        return np.asarray(self.origin_ne_m) + xy[..., ::-1] * self.m_per_cell

    def from_ne(self, ne_m: np.ndarray) -> np.ndarray:
        """NED ``(..., 2)`` (north_m, east_m) -> paper ``(..., 2)`` (x_cells, y_cells)."""
        rel = (np.asarray(ne_m, dtype=np.float64) - np.asarray(self.origin_ne_m)) / self.m_per_cell
        return rel[..., ::-1]


@dataclass(frozen=True, eq=False)
class World:
    """Everything the planner knows about the environment that is not a vehicle."""

    grid: GridMap
    static: ObstacleSet
    moving: MovingObstacleSet = field(default_factory=MovingObstacleSet)
    safety_radius_m: float = 1.5
    """Inflation of every obstacle: the vehicle centre must stay this far from its surface (m)."""
    vehicle_radius_m: float = 0.5
    """Physical radius of one vehicle (rotor tip to centre), used to count collisions (m)."""
    sensor_range_m: float = math.inf
    """Range at which a vehicle senses an obstacle's surface (m); ``inf`` = global view."""
    altitude_m: float = 10.0
    """Constant flight altitude above the NED origin (m); setpoints have ``down = -altitude_m``."""

    def __post_init__(self) -> None:
        for name in ("safety_radius_m", "vehicle_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise PlannerInputError(f"World.{name}", value, "a finite number >= 0")
        if not (self.sensor_range_m > 0.0):
            raise PlannerInputError(
                "World.sensor_range_m", self.sensor_range_m, "> 0 (inf allowed)"
            )
        if not math.isfinite(self.altitude_m):
            raise PlannerInputError("World.altitude_m", self.altitude_m, "a finite number")

    def static_occupancy(self) -> np.ndarray:
        """Occupancy ``(n_north, n_east)`` bool of all static obstacles, inflated (ground truth)."""
        occ = np.zeros(self.grid.shape, dtype=bool)
        for sl_n, sl_e, mask in rasterise(self.grid, self.static, self.safety_radius_m):
            occ[sl_n, sl_e] |= mask
        return occ


def rasterise(
    grid: GridMap, obstacles: ObstacleSet, inflate_m: float
) -> list[tuple[slice, slice, np.ndarray]]:
    """Occupied cells of each obstacle inflated by ``inflate_m`` (m), as bounding-box pieces.

    Returns one ``(rows, cols, mask)`` per obstacle, in obstacle order: ``mask`` is the bool
    occupancy of the sub-grid ``[rows, cols]``. Cost is proportional to each obstacle's area, not
    the map's.
    """
    pieces: list[tuple[slice, slice, np.ndarray]] = []
    reach = inflate_m + grid.half_diagonal_m
    for j, box in enumerate(obstacles.bounding_boxes()):
        lo = grid.cell_of(box[0] - reach)
        hi = grid.cell_of(box[1] + reach) + 1
        lo = np.clip(lo, 0, grid.shape)
        hi = np.clip(hi, 0, grid.shape)
        rows, cols = slice(int(lo[0]), int(hi[0])), slice(int(lo[1]), int(hi[1]))
        if hi[0] <= lo[0] or hi[1] <= lo[1]:  # wholly off the map: an empty piece
            shape = (max(int(hi[0] - lo[0]), 0), max(int(hi[1] - lo[1]), 0))
            pieces.append((rows, cols, np.zeros(shape, dtype=bool)))
            continue
        i, jj = np.meshgrid(np.arange(lo[0], hi[0]), np.arange(lo[1], hi[1]), indexing="ij")
        centres = grid.centre_of(np.stack([i, jj], axis=-1))
        single = ObstacleSet.of([obstacles.obstacles[j]])
        sd = single.signed_distance(centres)[..., 0] - inflate_m
        pieces.append((rows, cols, sd < grid.half_diagonal_m))
    return pieces


class KnownMaps:
    """Per-vehicle known static obstacles and the occupancy layers built from them.

    ``known[i, j]`` says vehicle ``i`` has sensed static obstacle ``j``. Vehicles with equal rows
    share one layer of ``stack`` (``set_id[i]`` is vehicle ``i``'s layer); layers are cached by
    known set, so a set seen before is never rasterised again.
    """

    def __init__(self, world: World, n_vehicles: int) -> None:
        self.world = world
        self.grid = world.grid
        self._pieces = rasterise(world.grid, world.static, world.safety_radius_m)
        m = len(world.static)
        self.global_view = math.isinf(world.sensor_range_m)
        self.known = np.full((n_vehicles, m), self.global_view, dtype=bool)
        self._layer_index: dict[bytes, int] = {}
        self._layers: list[np.ndarray] = []
        self.stack = np.zeros((0, *world.grid.shape), dtype=bool)
        self.set_id = np.zeros(n_vehicles, dtype=np.intp)
        self._assign()

    def _layer(self, row: np.ndarray) -> int:
        key = np.packbits(row).tobytes() + bytes([row.size % 256])
        idx = self._layer_index.get(key)
        if idx is None:
            occ = np.zeros(self.grid.shape, dtype=bool)
            for j in np.flatnonzero(row):
                sl_n, sl_e, mask = self._pieces[j]
                occ[sl_n, sl_e] |= mask
            idx = len(self._layers)
            self._layers.append(occ)
            self._layer_index[key] = idx
            self.stack = np.stack(self._layers)
        return idx

    def _assign(self) -> None:
        for i in range(self.known.shape[0]):
            self.set_id[i] = self._layer(self.known[i])

    def layer_key(self, i: int) -> int:
        """Identifier of vehicle ``i``'s known set (equal keys = equal occupancy)."""
        return int(self.set_id[i])

    def update(self, pos_ne_m: np.ndarray) -> np.ndarray:
        """Sense from positions ``(N, 2)``; returns ``(N,)`` bool: whose known map changed."""
        n = self.known.shape[0]
        if self.global_view or self.known.shape[1] == 0:
            return np.zeros(n, dtype=bool)
        sd = self.world.static.signed_distance(pos_ne_m)
        newly = (sd <= self.world.sensor_range_m) & ~self.known
        changed = newly.any(axis=1)
        if changed.any():
            self.known |= newly
            for i in np.flatnonzero(changed):
                self.set_id[i] = self._layer(self.known[i])
        return changed

    def occupied(self, cells: np.ndarray) -> np.ndarray:
        """Known occupancy of cells ``(N, K, 2)`` for vehicle rows ``0..N-1`` -> ``(N, K)`` bool.

        Off-map cells count as occupied.
        """
        cells = np.asarray(cells)
        rows = np.repeat(np.arange(cells.shape[0], dtype=np.intp), cells.shape[1])
        flat = np.ascontiguousarray(cells, dtype=np.intp).reshape(-1, 2)
        out = kernels.known_occupied(flat, rows, self.stack, self.set_id)
        return out.reshape(cells.shape[:-1])

    def occupancy(self, i: int) -> np.ndarray:
        """Known occupancy ``(n_north, n_east)`` of vehicle ``i`` (do not modify)."""
        return self._layers[int(self.set_id[i])]

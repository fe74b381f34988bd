"""Obstacles of the workspace: static circles and convex polygons, and moving circles.

All coordinates are local NED north-east metres. Every static obstacle carries its own repulsion
constant (the paper's ``k_o``, ``k_o1``, ... of Fig. 5); ``None`` means "use the planner default".
A non-convex obstacle is written as a union of convex polygons (e.g. the U trap is three
rectangles): convexity keeps the signed distance exact and the visibility-graph lower bound valid
(``fcdapf_mav.planner.visibility``).
"""

from __future__ import annotations

import bisect
import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.geometry import (
    flat_points,
    is_convex_polygon,
    orient_positive,
    polygon_edge_ends,
)


@dataclass(frozen=True)
class CircleObstacle:
    """A static disc: centre ``(north_m, east_m)`` and radius (m)."""

    centre_ne_m: tuple[float, float]
    radius_m: float
    k_repulsion: float | None = None
    """Repulsion constant k_o of this obstacle (Fig. 5); ``None`` = planner default."""

    def __post_init__(self) -> None:
        _check_point("CircleObstacle.centre_ne_m", self.centre_ne_m)
        if not (np.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise PlannerInputError("CircleObstacle.radius_m", self.radius_m, "a finite number > 0")


@dataclass(frozen=True)
class PolygonObstacle:
    """A static convex polygon given by its vertices ``((north_m, east_m), ...)``, any
    orientation."""

    vertices_ne_m: tuple[tuple[float, float], ...]
    k_repulsion: float | None = None
    """Repulsion constant k_o of this obstacle (Fig. 5); ``None`` = planner default."""

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices_ne_m, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise PlannerInputError(
                "PolygonObstacle.vertices_ne_m",
                self.vertices_ne_m,
                "at least 3 finite (n, e) pairs",
            )
        if not is_convex_polygon(v):
            raise PlannerInputError(
                "PolygonObstacle.vertices_ne_m",
                self.vertices_ne_m,
                "a convex polygon (write a non-convex obstacle as a union of convex ones)",
            )


StaticObstacle = CircleObstacle | PolygonObstacle


@dataclass(frozen=True)
class MovingObstacle:
    """A disc moving along straight waypoint legs at constant speed.

    Before ``start_time_s`` it waits at the first waypoint. After the last waypoint it holds there
    (``loop=False``) or flies back to the first waypoint and starts again (``loop=True``).
    """

    waypoints_ne_m: tuple[tuple[float, float], ...]
    speed_m_s: float
    radius_m: float
    start_time_s: float = 0.0
    loop: bool = False
    k_repulsion: float | None = None
    """Repulsion constant of this obstacle; ``None`` = planner default for moving obstacles."""

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints_ne_m, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 1 or not np.all(np.isfinite(w)):
            raise PlannerInputError(
                "MovingObstacle.waypoints_ne_m",
                self.waypoints_ne_m,
                "at least 1 finite (n, e) pair",
            )
        for name in ("speed_m_s", "radius_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise PlannerInputError(f"MovingObstacle.{name}", value, "a finite number > 0")
        if not np.isfinite(self.start_time_s):
            raise PlannerInputError("MovingObstacle.start_time_s", self.start_time_s, "finite")

    @functools.cached_property
    def _legs_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Waypoints (closed if ``loop``) and the cumulative path length at each (computed once:
        a simulation asks for a position every step)."""
        w = np.asarray(self.waypoints_ne_m, dtype=np.float64)
        if self.loop and w.shape[0] > 1:
            w = np.vstack([w, w[:1]])
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))])
        return w, cum

    @property
    def path_length_m(self) -> float:
        """Length of the waypoint path (closed if ``loop``) (m)."""
        return float(self._legs_arrays[1][-1])

    @property
    def finish_time_s(self) -> float:
        """Time at which the obstacle stops for good (s); ``inf`` if it loops."""
        length = self.path_length_m
        if self.loop and length > 0.0:
            return float("inf")
        return self.start_time_s + length / self.speed_m_s

    @functools.cached_property
    def _legs_lists(self) -> tuple[list[float], list[float], list[float]]:
        """``_legs_arrays`` as Python floats (cumulative length, north, east) for
        :meth:`position_at`, which a simulation calls every step."""
        w, cum = self._legs_arrays
        return cum.tolist(), w[:, 0].tolist(), w[:, 1].tolist()

    def position_at(self, t_s: float) -> np.ndarray:
        """Position ``(2,)`` (north_m, east_m) at time ``t_s`` (s)."""
        cum, north, east = self._legs_lists
        if cum[-1] <= 0.0:
            return np.array([north[0], east[0]])
        s = self.speed_m_s * max(t_s - self.start_time_s, 0.0)
        s = s % cum[-1] if self.loop else min(s, cum[-1])
        return np.array([_interp(s, cum, north), _interp(s, cum, east)])

    def velocity_at(self, t_s: float) -> np.ndarray:
        """Velocity ``(2,)`` (m/s) at time ``t_s``: the current leg's direction times the speed."""
        w, cum = self._legs_arrays
        moving = t_s >= self.start_time_s and cum[-1] > 0.0
        s = self.speed_m_s * max(t_s - self.start_time_s, 0.0)
        if not moving or (not self.loop and s >= cum[-1]):
            return np.zeros(2)
        s = s % cum[-1] if self.loop else s
        leg = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2))
        d = w[leg + 1] - w[leg]
        return d / np.linalg.norm(d) * self.speed_m_s


def _interp(x: float, xp: list[float], fp: list[float]) -> float:
    """``np.interp(x, xp, fp)`` for one finite ``x`` on Python lists, by NumPy's formula and
    cases (clamped at the ends, exact at a node, slope times offset plus the left value)."""
    if x > xp[-1]:
        return fp[-1]
    if x < xp[0]:
        return fp[0]
    j = bisect.bisect_right(xp, x) - 1  # xp[j] <= x < xp[j + 1]
    if j == len(xp) - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return slope * (x - xp[j]) + fp[j]


@dataclass(frozen=True, eq=False)
class ObstacleSet:
    """Static obstacles packed into arrays for vectorised signed distances.

    Obstacle ``j`` (``0 .. M-1``) keeps the order of the input sequence. Circles and polygons are
    stored separately; ``circle_ids`` and ``polygon_ids`` map them back to ``j``.
    """

    obstacles: tuple[StaticObstacle, ...]
    circle_centres_ne_m: np.ndarray = field(init=False, repr=False)
    circle_radii_m: np.ndarray = field(init=False, repr=False)
    circle_ids: np.ndarray = field(init=False, repr=False)
    polygon_vertices_ne_m: np.ndarray = field(init=False, repr=False)
    polygon_valid: np.ndarray = field(init=False, repr=False)
    polygon_edge_ends_ne_m: np.ndarray = field(init=False, repr=False)
    polygon_ids: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        circles = [(j, o) for j, o in enumerate(self.obstacles) if isinstance(o, CircleObstacle)]
        polys = [(j, o) for j, o in enumerate(self.obstacles) if isinstance(o, PolygonObstacle)]
        centres = np.array([o.centre_ne_m for _, o in circles], dtype=np.float64).reshape(-1, 2)
        radii = np.array([o.radius_m for _, o in circles], dtype=np.float64)
        vmax = max((len(o.vertices_ne_m) for _, o in polys), default=3)
        verts = np.zeros((len(polys), vmax, 2))
        valid = np.zeros((len(polys), vmax), dtype=bool)
        for p, (_, o) in enumerate(polys):
            v = orient_positive(np.asarray(o.vertices_ne_m, dtype=np.float64))
            verts[p, : len(v)] = v
            verts[p, len(v) :] = v[-1]
            valid[p, : len(v)] = True
        object.__setattr__(self, "circle_centres_ne_m", centres)
        object.__setattr__(self, "circle_radii_m", radii)
        object.__setattr__(self, "circle_ids", np.array([j for j, _ in circles], dtype=np.intp))
        object.__setattr__(self, "polygon_vertices_ne_m", verts)
        object.__setattr__(self, "polygon_valid", valid)
        object.__setattr__(self, "polygon_edge_ends_ne_m", polygon_edge_ends(verts, valid))
        object.__setattr__(self, "polygon_ids", np.array([j for j, _ in polys], dtype=np.intp))

    @classmethod
    def of(cls, obstacles: Sequence[StaticObstacle]) -> ObstacleSet:
        """Build from any sequence of static obstacles."""
        return cls(tuple(obstacles))

    def __len__(self) -> int:
        return len(self.obstacles)

    def k_repulsion(self, default: float) -> np.ndarray:
        """Per-obstacle repulsion constants ``(M,)``, ``default`` where an obstacle has none."""
        return np.array(
            [default if o.k_repulsion is None else o.k_repulsion for o in self.obstacles],
            dtype=np.float64,
        )

    def signed_distance(self, points_ne_m: np.ndarray) -> np.ndarray:
        """Signed distance from points ``(..., 2)`` to every obstacle -> ``(..., M)`` (m): the
        circles' and the polygons' (``geometry.py``) in one compiled call."""
        points_ne_m = np.asarray(points_ne_m, dtype=np.float64)
        out = kernels.obstacle_signed_distance(
            flat_points(points_ne_m),
            self.circle_centres_ne_m,
            self.circle_radii_m,
            self.circle_ids,
            self.polygon_vertices_ne_m,
            self.polygon_valid,
            self.polygon_edge_ends_ne_m,
            self.polygon_ids,
            len(self.obstacles),
        )
        return out.reshape(*points_ne_m.shape[:-1], len(self.obstacles))

    def bounding_boxes(self) -> np.ndarray:
        """Axis-aligned bounds ``(M, 2, 2)``: ``[j, 0]`` = (north_min, east_min), ``[j, 1]`` =
        max."""
        boxes = np.empty((len(self.obstacles), 2, 2))
        for j, o in enumerate(self.obstacles):
            if isinstance(o, CircleObstacle):
                c = np.asarray(o.centre_ne_m)
                boxes[j] = [c - o.radius_m, c + o.radius_m]
            else:
                v = np.asarray(o.vertices_ne_m)
                boxes[j] = [v.min(axis=0), v.max(axis=0)]
        return boxes


@dataclass(frozen=True)
class MovingObstacleSet:
    """Moving obstacles with vectorised positions in time."""

    obstacles: tuple[MovingObstacle, ...] = ()

    def __len__(self) -> int:
        return len(self.obstacles)

    @property
    def radii_m(self) -> np.ndarray:
        """Radii ``(Mm,)`` (m)."""
        return np.array([o.radius_m for o in self.obstacles], dtype=np.float64)

    def k_repulsion(self, default: float) -> np.ndarray:
        """Per-obstacle repulsion constants ``(Mm,)``."""
        return np.array(
            [default if o.k_repulsion is None else o.k_repulsion for o in self.obstacles],
            dtype=np.float64,
        )

    def positions_at(self, t_s: float) -> np.ndarray:
        """Positions ``(Mm, 2)`` (north_m, east_m) at time ``t_s``."""
        out = np.empty((len(self.obstacles), 2))
        for j, o in enumerate(self.obstacles):
            out[j] = o.position_at(t_s)
        return out

    def velocities_at(self, t_s: float) -> np.ndarray:
        """Velocities ``(Mm, 2)`` (m/s) at time ``t_s``."""
        if not self.obstacles:
            return np.zeros((0, 2))
        return np.stack([o.velocity_at(t_s) for o in self.obstacles])

    @property
    def finish_time_s(self) -> float:
        """Time after which no obstacle moves any more (s); 0 if there are none."""
        return max((o.finish_time_s for o in self.obstacles), default=0.0)


def _check_point(name: str, value: object) -> None:
    p = np.asarray(value, dtype=np.float64)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise PlannerInputError(name, value, "a finite (north_m, east_m) pair")

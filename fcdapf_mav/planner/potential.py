"""Potential maps per vehicle: the paper's environment matrices of Fig. 4 (FCD) and Fig. 5 (FCDAPF).

The paper evaluates, for every cell ``(I, J)`` of a 100 x 100 map and every robot,

    U(I, J) = S_G + sum_j k_Rj / S_Rj + k_o / S_o,        U := min(U, 300)

with ``S = sqrt((I/10 - x/10)^2 + (J/10 - y/10)^2)``: every distance is in cells divided by 10. Here
every distance is in metres divided by ``length_scale_m`` (default 10 m, i.e. 10 paper cells at the
default 1 m per cell), so with the defaults the numbers are exactly the paper's:

* attraction (``S_G``): ``k_att * |c - goal| / L`` -- a cone, minimal at the goal;
* vehicle repulsion: ``k_Rj / (|c - p_j| / L)`` for every other vehicle ``j`` (point vehicles);
* obstacle repulsion: ``k_o / (d_o(c) / L)`` where ``d_o`` is the distance from the cell centre to
  the surface of the obstacle inflated by the safety radius (the paper's obstacles are points, ours
  have a size; inside or on the inflated obstacle the term is infinite);
* everything capped at ``cap`` (default 300), and every occupied or off-map cell is set to ``cap``.

FCD, the paper's baseline, is read as the *unweighted* cell decomposition: attraction only, obstacle
cells marked impassable at the cap, no repulsion weights (the weights are what the paper adds,
sec. II.C last paragraph). FCDAPF adds the repulsion terms.

The functions here broadcast over any leading shape, so the same code evaluates a vehicle's 3 x 3
neighbourhood at run time (cost independent of the map size) and the whole map for plots and tests
(:func:`potential_map`, no Python loop over cells).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.grid import World


@dataclass(frozen=True)
class PotentialParams:
    """Constants of the potential maps (dimensionless unless stated)."""

    k_att: float = 1.0
    """Attraction constant: potential per ``length_scale_m`` of distance to the goal (Fig. 5
    S_G)."""
    k_vehicle: float = 0.2
    """Default repulsion constant k_Rj of every vehicle (Fig. 5), overridable per vehicle."""
    k_obstacle: float = 0.2
    """Default repulsion constant k_o of every static obstacle (Fig. 5), overridable per
    obstacle."""
    k_moving: float = 0.5
    """Default repulsion constant of every moving obstacle."""
    cap: float = 300.0
    """Upper bound of the potential, and the value of impassable cells (Fig. 4/5: 300)."""
    length_scale_m: float = 10.0
    """Distances are divided by this (m): the paper's ``/10`` on cell indices at 1 m per cell."""

    def __post_init__(self) -> None:
        for name in ("k_att", "k_vehicle", "k_obstacle", "k_moving"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise PlannerInputError(f"PotentialParams.{name}", value, "a finite number >= 0")
        for name in ("cap", "length_scale_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise PlannerInputError(f"PotentialParams.{name}", value, "a finite number > 0")


def attraction(
    points_ne_m: np.ndarray, goal_ne_m: np.ndarray, k_att: np.ndarray | float, length_scale_m: float
) -> np.ndarray:
    """Attraction ``k_att * |p - goal| / L`` (the paper's ``S_G``) for points ``(..., 2)`` ->
    ``(...)``.

    ``goal_ne_m`` and ``k_att`` broadcast against the point dimensions.
    """
    d = points_ne_m - goal_ne_m
    return np.asarray(k_att) * np.sqrt(np.einsum("...i,...i->...", d, d)) / length_scale_m


def repulsion(
    dist_m: np.ndarray, k: np.ndarray | float, length_scale_m: float, mask: np.ndarray | None = None
) -> np.ndarray:
    """Sum over the last axis of ``k_j / (d_j / L)`` for distances ``(..., J)`` -> ``(...)``.

    A distance ``<= 0`` (on or inside an inflated obstacle, or on another vehicle) contributes
    ``inf``; ``mask (..., J)`` False drops a term (an unknown obstacle, a vehicle out of range).
    """
    k = np.broadcast_to(np.asarray(k, dtype=np.float64), dist_m.shape)
    with np.errstate(divide="ignore"):
        terms = np.where(dist_m > 0.0, k * length_scale_m / np.maximum(dist_m, 1e-300), np.inf)
    terms = np.where(k > 0.0, terms, 0.0)
    if mask is not None:
        terms = np.where(mask, terms, 0.0)
    return terms.sum(axis=-1)


def potential_map(
    world: World,
    occupancy: np.ndarray,
    goal_ne_m: np.ndarray,
    params: PotentialParams,
    *,
    weighted: bool,
    others_ne_m: np.ndarray | None = None,
    k_others: np.ndarray | None = None,
    known_static: np.ndarray | None = None,
    moving_ne_m: np.ndarray | None = None,
    k_att: float | None = None,
) -> np.ndarray:
    """Whole-map potential of one vehicle, ``(n_north, n_east)`` (Fig. 4 if not ``weighted``, else
    5).

    ``occupancy (n_north, n_east)`` is the vehicle's known inflated occupancy; ``others_ne_m (J,
    2)`` the other vehicles with constants ``k_others (J,)``; ``known_static (M,)`` which static
    obstacles the vehicle knows (default all); ``moving_ne_m (Mm, 2)`` the visible moving obstacles.
    Vectorised by broadcasting over all cells.
    """
    centres = world.grid.centres()
    L = params.length_scale_m
    u = attraction(centres, np.asarray(goal_ne_m), params.k_att if k_att is None else k_att, L)
    if weighted:
        if others_ne_m is not None and len(others_ne_m):
            diff = centres[..., None, :] - np.asarray(others_ne_m)
            d = np.sqrt(np.einsum("...i,...i->...", diff, diff))
            k = params.k_vehicle if k_others is None else np.asarray(k_others)
            u = u + repulsion(d, k, L)
        if len(world.static):
            sd = world.static.signed_distance(centres) - world.safety_radius_m
            mask = None if known_static is None else np.asarray(known_static, dtype=bool)
            u = u + repulsion(sd, world.static.k_repulsion(params.k_obstacle), L, mask)
        if moving_ne_m is not None and len(moving_ne_m):
            diff = centres[..., None, :] - np.asarray(moving_ne_m)
            sd = np.sqrt(np.einsum("...i,...i->...", diff, diff)) - (
                world.moving.radii_m + world.safety_radius_m
            )
            u = u + repulsion(sd, world.moving.k_repulsion(params.k_moving), L)
    u = np.minimum(u, params.cap)
    return np.where(occupancy, params.cap, u)

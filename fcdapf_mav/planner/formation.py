"""V formation (paper sec. II.B, eqs 13-16) and the assignment of vehicles to its slots.

The paper prints, for follower ``i = 1..n`` on each branch of a leader at ``(x, y)``::

    (13) y_i^L = y + i D cos(theta1)        (15) y_i^R = y + i D cos(theta2)
    (14) x_i^L = x + i D sin(theta1)        (16) y_i^L = y + i D cos(theta1)   <- repeats (13)

Eq. 16 is a typo: it must give the right branch's ``x``, ``x_i^R = x + i D sin(theta2)``, the twin
of (14). (The paper's ``D_i^L = D_i^R = D`` is the spacing between neighbours along a branch.)

Angle convention: with the paper's ``x`` east and ``y`` north (``grid.PaperFrame``), ``(sin t, cos
t)`` = ``(east, north)`` is the unit vector at *bearing* ``t``: eqs 13-16 place the i-th follower of
a branch at distance ``i D`` from the leader along the bearing ``theta`` (radians, clockwise from
north, the NED yaw convention). So in local NED::

    north_i = north_leader + i D cos(theta),   east_i = east_leader + i D sin(theta)

A V with formation heading ``psi`` (the direction the leader flies, at the tip) and half-opening
angle ``alpha`` has ``theta1 = psi + pi + alpha`` (left branch, behind-left) and
``theta2 = psi + pi - alpha`` (right branch, behind-right): :func:`v_slots_for_heading`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from fcdapf_mav.planner.errors import PlannerInputError


def v_slots(
    leader_ne_m: np.ndarray,
    n_left: int,
    n_right: int,
    spacing_m: float,
    theta1_rad: float,
    theta2_rad: float,
) -> np.ndarray:
    """Slots of a V formation, eqs 13-16 (typo fixed), in local NED metres.

    Returns ``(1 + n_left + n_right, 2)``: row 0 is the leader, rows ``1..n_left`` the left branch
    ``i = 1..n_left``, then the right branch ``i = 1..n_right``. Angles are bearings (module doc).
    """
    leader = np.asarray(leader_ne_m, dtype=np.float64)
    if leader.shape != (2,) or not np.all(np.isfinite(leader)):
        raise PlannerInputError("leader_ne_m", leader_ne_m, "a finite (north_m, east_m) pair")
    for name, value in (("n_left", n_left), ("n_right", n_right)):
        if not (isinstance(value, int | np.integer) and value >= 0):
            raise PlannerInputError(name, value, "an int >= 0")
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise PlannerInputError("spacing_m", spacing_m, "a finite number > 0")
    for name, value in (("theta1_rad", theta1_rad), ("theta2_rad", theta2_rad)):
        if not math.isfinite(value):
            raise PlannerInputError(name, value, "a finite angle (rad)")
    i_left = np.arange(1, n_left + 1, dtype=np.float64)
    i_right = np.arange(1, n_right + 1, dtype=np.float64)
    left = np.stack(
        [
            leader[0] + i_left * spacing_m * math.cos(theta1_rad),  # eq. 13 (y = north)
            leader[1] + i_left * spacing_m * math.sin(theta1_rad),  # eq. 14 (x = east)
        ],
        axis=1,
    )
    right = np.stack(
        [
            leader[0] + i_right * spacing_m * math.cos(theta2_rad),  # eq. 15
            leader[1] + i_right * spacing_m * math.sin(theta2_rad),  # eq. 16, corrected
        ],
        axis=1,
    )
    return np.vstack([leader[None], left, right])


def v_slots_for_heading(
    leader_ne_m: np.ndarray,
    n_left: int,
    n_right: int,
    spacing_m: float,
    heading_rad: float,
    half_angle_rad: float,
) -> np.ndarray:
    """V slots for a formation heading ``psi`` and half-opening ``alpha`` (rad); see
    :func:`v_slots`."""
    if not (math.isfinite(half_angle_rad) and 0.0 < half_angle_rad < math.pi / 2):
        raise PlannerInputError("half_angle_rad", half_angle_rad, "an angle in (0, pi/2) rad")
    return v_slots(
        leader_ne_m,
        n_left,
        n_right,
        spacing_m,
        heading_rad + math.pi + half_angle_rad,
        heading_rad + math.pi - half_angle_rad,
    )


def assign_slots(
    positions_ne_m: np.ndarray, slots_ne_m: np.ndarray, leader_index: int, leader_slot: int = 0
) -> np.ndarray:
    """Assign vehicles to slots, leader fixed, followers by minimum total distance (Hungarian).

    ``positions_ne_m (N, 2)``, ``slots_ne_m (N, 2)``. Returns ``slot_of (N,)``: vehicle ``i`` takes
    slot ``slot_of[i]``; a permutation with ``slot_of[leader_index] == leader_slot``.
    """
    pos = np.asarray(positions_ne_m, dtype=np.float64)
    slots = np.asarray(slots_ne_m, dtype=np.float64)
    n = pos.shape[0]
    if pos.shape != (n, 2) or slots.shape != (n, 2):
        raise PlannerInputError("slots_ne_m", slots_ne_m, f"({n}, 2) slots for {n} vehicles")
    if not (0 <= leader_index < n and 0 <= leader_slot < n):
        raise PlannerInputError("leader_index", leader_index, f"an index in 0..{n - 1}")
    followers = np.array([i for i in range(n) if i != leader_index], dtype=np.intp)
    free_slots = np.array([s for s in range(n) if s != leader_slot], dtype=np.intp)
    slot_of = np.empty(n, dtype=np.intp)
    slot_of[leader_index] = leader_slot
    if followers.size:
        cost = np.linalg.norm(pos[followers, None, :] - slots[None, free_slots, :], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        slot_of[followers[rows]] = free_slots[cols]
    return slot_of

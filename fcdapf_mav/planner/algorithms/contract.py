"""The planner contract: what the ground station and the offline simulator call, and what
they get back.

``PlanningAlgorithm.tick(t_s, pos_ne_m (N, 2), vel_ne_m_s (N, 2), moving_ne_m (Mm, 2) | None) ->
PlanOutput``. The caller owns time; the planner keeps only the small per-vehicle state of its
method (commanded heading, progress tracker, escape mode). :class:`PlannerParams` are the
parameters every grid algorithm shares, :class:`VehicleStatus` what a tick did with each vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from fcdapf_mav.planner.errors import PlannerInputError
from fcdapf_mav.planner.grid import World
from fcdapf_mav.planner.potential import PotentialParams


class VehicleStatus(IntEnum):
    """What the planner is doing with one vehicle this tick."""

    EN_ROUTE = 0
    """Descending the potential map toward the goal."""
    AT_GOAL = 1
    """Within the capture radius: the setpoint is the goal itself."""
    LOCAL_MINIMUM = 2
    """No neighbouring cell is lower than the vehicle's own: holding at the cell centre."""
    ESCAPING = 3
    """FCDAPF escape from a local minimum is active (wall following, ``fcdapf.py``)."""


EN_ROUTE, AT_GOAL = int(VehicleStatus.EN_ROUTE), int(VehicleStatus.AT_GOAL)
LOCAL_MINIMUM, ESCAPING = int(VehicleStatus.LOCAL_MINIMUM), int(VehicleStatus.ESCAPING)
"""The statuses as plain ints, for a tick's array operations: NumPy compares an int8 array with an
IntEnum member about 15 us slower than with an int (7 % of a tick where a tick did it thrice)."""


@dataclass(frozen=True)
class PlannerParams:
    """Parameters shared by the grid algorithms (units in every name or field doc)."""

    potential: PotentialParams = field(default_factory=PotentialParams)
    cruise_speed_m_s: float = 5.0
    """Speed commanded when the fuzzy speed fraction is 1 (m/s)."""
    planner_period_s: float = 0.1
    """Nominal time between ticks (s); the setpoint is one period of flight ahead."""
    capture_radius_m: float = 1.5
    """Within this distance of its goal a vehicle is sent to the goal directly (m)."""
    min_separation_m: float = 2.0
    """Desired minimum distance between vehicle centres (m): clearance reference of the fuzzy input
    and radius around other vehicles treated as a wall while escaping."""
    max_neighbours: int = 8
    """Each vehicle is repelled by at most this many nearest other vehicles (bounds the cost)."""
    neighbour_radius_m: float = math.inf
    """Vehicles farther than this do not repel (m); ``inf`` = the paper's sum over all."""
    moving_capture_margin_m: float = 3.0
    """A goal closer than this to a visible inflated moving obstacle is not captured (m)."""
    brake_accel_m_s2: float = 1.5
    """Deceleration the planner assumes (m/s^2), half the vehicles' 3 m/s^2 to absorb tracking lag:
    the speed is capped at ``sqrt(2 a d)`` with ``d`` the smaller of the distance to goal and the
    clearance minus one period of flight at the current speed, so the vehicle can stop in time."""
    yaw_hold_speed_m_s: float = 0.5
    """Below this commanded speed the yaw setpoint is held (m/s)."""
    no_progress_window_s: float = 4.0
    """FCDAPF: no progress if the distance to goal has not dropped by ``no_progress_min_m`` in this
    long (s)."""
    no_progress_min_m: float = 0.5
    """FCDAPF: minimum improvement that counts as progress (m)."""
    wall_leave_margin_m: float = 2.0
    """FCDAPF: wall following ends once the vehicle is this much closer to its goal than it has ever
    been before the escape started (m)."""
    escape_speed_m_s: float = 1.5
    """FCDAPF: speed limit while following a wall, low enough never to skip a cell (m/s)."""
    wall_max_duration_s: float = 90.0
    """FCDAPF: after this long following one wall, the escape switches hand (s)."""

    def __post_init__(self) -> None:
        positive = (
            "cruise_speed_m_s",
            "planner_period_s",
            "capture_radius_m",
            "no_progress_window_s",
            "wall_max_duration_s",
            "brake_accel_m_s2",
            "escape_speed_m_s",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise PlannerInputError(f"PlannerParams.{name}", value, "a finite number > 0")
        for name in (
            "min_separation_m",
            "moving_capture_margin_m",
            "yaw_hold_speed_m_s",
            "no_progress_min_m",
            "wall_leave_margin_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise PlannerInputError(f"PlannerParams.{name}", value, "a finite number >= 0")
        if not (isinstance(self.max_neighbours, int) and self.max_neighbours >= 0):
            raise PlannerInputError(
                "PlannerParams.max_neighbours", self.max_neighbours, "an int >= 0"
            )
        if not (self.neighbour_radius_m > 0.0):
            raise PlannerInputError(
                "PlannerParams.neighbour_radius_m", self.neighbour_radius_m, "> 0 (inf allowed)"
            )


@dataclass(frozen=True, eq=False)
class PlanOutput:
    """One tick's commands for N vehicles (local NED)."""

    t_s: float
    """Time of the tick (s, the caller's clock)."""
    setpoint_ned_m: np.ndarray
    """(N, 3) next position setpoint (m); down = -altitude."""
    vel_ff_ned_m_s: np.ndarray
    """(N, 3) velocity feed-forward (m/s), horizontal."""
    yaw_rad: np.ndarray
    """(N,) yaw setpoint (rad, clockwise from north)."""
    status: np.ndarray
    """(N,) int8 :class:`VehicleStatus` values."""
    overridden: np.ndarray
    """(N,) bool: the final safety check replaced the method's setpoint."""
    goal_ne_m: np.ndarray
    """(N, 2) goal (formation slot) of each vehicle (m)."""


@runtime_checkable
class PlanningAlgorithm(Protocol):
    """What the ground station and the offline simulator need from a planner."""

    name: ClassVar[str]
    world: World
    goals_ne_m: np.ndarray

    def set_goals(self, goals_ne_m: np.ndarray) -> None:
        """Replace the goals ``(N, 2)`` (m)."""

    def tick(
        self,
        t_s: float,
        pos_ne_m: np.ndarray,
        vel_ne_m_s: np.ndarray,
        moving_ne_m: np.ndarray | None = None,
    ) -> PlanOutput:
        """Plan one tick from positions ``(N, 2)`` (m), velocities ``(N, 2)`` (m/s) and the observed
        moving-obstacle positions ``(Mm, 2)`` (m, in ``world.moving`` order; a NaN row = that
        obstacle is not observed now, ``None`` = none is). Moving-obstacle velocities are estimated
        from consecutive ticks. ``t_s`` is the caller's clock (s)."""

"""A validated scenario, in local NED metres: what the planner, the simulator and the ground
station use (the file it came from is ``planner/scenario_file.py``; the checks between the two are
``planner/scenario_build.py``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from fcdapf_mav.planner.algorithms import PlannerParams, PlanningAlgorithm, make_planner
from fcdapf_mav.planner.fuzzy import FuzzySurface
from fcdapf_mav.planner.grid import PaperFrame, World
from fcdapf_mav.planner.scenario_file import MetricsSpec, SimSpec

ROLES = ("leader", "follower")
PHYSICS_STEP_S = 0.002
"""Step of the 12-state model (s): a simulator step that is a multiple of it can fly that model."""


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of the scenario (local NED metres)."""

    name: str
    role: str
    start_ne_m: tuple[float, float]
    goal_ne_m: tuple[float, float] | None
    k_att: float | None = None
    """Attraction constant of this vehicle (Fig. 5); ``None`` = algorithm default."""
    k_repulsion: float | None = None
    """Repulsion constant k_R of this vehicle felt by the others; ``None`` = default."""


@dataclass(frozen=True)
class FormationSpec:
    """How the goals are obtained: ``explicit`` goals, or a ``v`` formation (eqs 13-16)."""

    kind: str = "explicit"
    spacing_m: float | None = None
    theta1_rad: float | None = None
    theta2_rad: float | None = None
    assign: str = "hungarian"


def steps_per_period(period_s: float, dt_s: float) -> int | None:
    """``period_s / dt_s`` if it is a whole number >= 1 (within 1e-9), else None: the simulator
    steps a whole number of times per planner tick."""
    ratio = period_s / dt_s
    k = round(ratio)
    return k if k >= 1 and abs(ratio - k) <= 1e-9 else None


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario in local NED metres."""

    name: str
    description: str
    source: str
    frame: PaperFrame
    world: World
    vehicles: tuple[VehicleSpec, ...]
    goals_ne_m: np.ndarray
    """(N, 2) goal (formation slot) of each vehicle after assignment (m)."""
    leader_index: int
    formation: FormationSpec
    algorithm: str
    params: PlannerParams
    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    sim: SimSpec = field(default_factory=SimSpec)

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.vehicles)

    @property
    def names(self) -> tuple[str, ...]:
        """Vehicle names in order."""
        return tuple(v.name for v in self.vehicles)

    @property
    def starts_ne_m(self) -> np.ndarray:
        """(N, 2) start positions (m)."""
        return np.array([v.start_ne_m for v in self.vehicles], dtype=np.float64)

    def k_att(self) -> np.ndarray:
        """(N,) attraction constants with defaults filled in."""
        d = self.params.potential.k_att
        return np.array([d if v.k_att is None else v.k_att for v in self.vehicles])

    def k_vehicle(self) -> np.ndarray:
        """(N,) vehicle repulsion constants with defaults filled in."""
        d = self.params.potential.k_vehicle
        return np.array([d if v.k_repulsion is None else v.k_repulsion for v in self.vehicles])

    def make_planner(
        self, algorithm: str | None = None, surface: FuzzySurface | None = None
    ) -> PlanningAlgorithm:
        """Build the scenario's planner (or ``algorithm``, by registry name)."""
        return make_planner(
            algorithm or self.algorithm,
            self.world,
            self.goals_ne_m,
            params=self.params,
            k_att=self.k_att(),
            k_vehicle=self.k_vehicle(),
            surface=surface,
        )

    def with_planner_period(self, period_s: float) -> Scenario:
        """This scenario with the planner ticking every ``period_s`` (s) (the ground station's
        planning period). The simulator step is shrunk to a divisor of it if it is not one,
        preferring a step the 12-state model can take (a multiple of ``PHYSICS_STEP_S``)."""
        dt = float(self.sim.dt_s)
        if steps_per_period(period_s, dt) is None:
            first = max(1, math.ceil(period_s / dt - 1e-9))
            physical = [
                k
                for k in range(first, first + 64)
                if steps_per_period(period_s / k, PHYSICS_STEP_S) is not None
            ]
            dt = period_s / (physical[0] if physical else first)
        params = replace(self.params, planner_period_s=period_s)
        return replace(self, params=params, sim=replace(self.sim, dt_s=dt))

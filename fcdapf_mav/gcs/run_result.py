"""What a run of the ground station leaves: :class:`RunResult`, and its run folder's name."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from fcdapf_mav.gcs.errors import GcsError
from fcdapf_mav.gcs.watch import Fault
from fcdapf_mav.logs.export import ExportResult


@dataclass
class FlightSpan:
    """Vehicle and wall time from the first connection to the last vehicle command: the
    speed-up a run achieved (``fcdapf-gcs --speedup K`` asks for at most K)."""

    vehicle_s: float = 0.0
    wall_s: float = 0.0
    began: bool = False
    _t0: float = 0.0
    _wall0: float = 0.0

    def begin(self, vehicle_now_s: float) -> None:
        self._t0, self._wall0, self.began = vehicle_now_s, time.monotonic(), True

    def end(self, vehicle_now_s: float) -> None:
        self.vehicle_s = max(0.0, vehicle_now_s - self._t0)
        self.wall_s = time.monotonic() - self._wall0

    @property
    def achieved_speedup(self) -> float | None:
        """Vehicle seconds per wall second over the span (None before it ended)."""
        return self.vehicle_s / self.wall_s if self.wall_s > 0 and self.vehicle_s > 0 else None

    def as_dict(self) -> dict[str, float | None]:
        x = self.achieved_speedup
        return {
            "vehicle_s": round(self.vehicle_s, 3),
            "wall_s": round(self.wall_s, 3),
            "speedup_achieved": None if x is None else round(x, 2),
        }


@dataclass
class RunResult:
    """Outcome of :func:`run_mission`."""

    ok: bool
    run_dir: Path
    reason: str = ""
    error: BaseException | None = None
    first_formed_s: float | None = None
    """Planning time (s) at which the formation first formed and then held for the dwell
    (``fcdapf_mav.formation_detector``); None if it never did."""
    held_fraction: float | None = None
    """Fraction of the planning time after ``first_formed_s`` during which it was formed."""
    min_separation_m: float = math.inf
    export: ExportResult | None = None
    setpoint_times_s: dict[str, list[float]] = field(default_factory=dict)
    """Vehicle time (s) of every setpoint sent, per vehicle (with ``record_setpoint_times``)."""
    setpoint_wall_s: dict[str, list[float]] = field(default_factory=dict)
    """Wall time (s, monotonic) of the same setpoints."""
    plan_ticks: int = 0
    """Planning-loop iterations."""
    plan_wall_s: list[float] = field(default_factory=list)
    """Wall time (s) spent in each planner call (with ``record_setpoint_times``)."""
    planning_vehicle_s: tuple[float, float] | None = None
    """(start, end) of the planning phase on the run's vehicle clock (s)."""
    wall_s: float = 0.0
    faults: list[Fault] = field(default_factory=list)
    """Vehicles that dropped out while planning (link loss, disarm, mode, ground, map)."""
    failsafe: list[str] = field(default_factory=list)
    """What the failsafe did to each vehicle (empty when the run ended normally)."""
    span: FlightSpan = field(default_factory=FlightSpan)
    """Vehicle and wall time of the flight (connect to the last command)."""
    invalid: bool = False
    """The run could not start for a reason in the user's hands (a port in use): exit 2."""


def new_run_dir(base: Path) -> Path:
    """``base/<YYYYmmdd-HHMMSS>[-k]``, created, unique."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base.mkdir(parents=True, exist_ok=True)
    for k in range(1000):
        d = base / (stamp if k == 0 else f"{stamp}-{k}")
        try:
            d.mkdir()
            return d
        except FileExistsError:
            continue
    raise GcsError(f"cannot create a run folder under {base}")

"""The offline twin of a mission: its scenario flown by the offline simulator on the 12-state
model, planning at the ground station's rate.

A lockstep run of the mission over MAVLink (``Runner(mission, lockstep=True)``) and its twin
share the scenario, the planner and its period (the mission's ``rates.plan_hz``: the mission
loader sets the scenario's planner period from it), the formation criterion, and the vehicle
model and flight controller (the emulator flies ``control.Fleet``, the twin
``planner.fleet_model.FleetModel``). What is left between them is the stack itself: takeoff and
mode changes before planning, telemetry and setpoints as MAVLink (float32) at their own rates,
the emulator's 2 ms steps. ``benchmarks/bench_gcs.py`` and the sweep's MAVLink runs
(``sweep/mavlink.py``) compare against it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fcdapf_mav.gcs.mission import Mission
    from fcdapf_mav.planner.fuzzy import FuzzySurface
    from fcdapf_mav.planner.sim import SimResult


def fly_offline_twin(
    mission: Mission,
    algorithm: str | None = None,
    t_max_s: float | None = None,
    surface: FuzzySurface | None = None,
) -> SimResult:
    """The mission's scenario on the 12-state model (``planner.simulate``); ``algorithm``
    defaults to the scenario's, ``t_max_s`` to its ``sim.t_max_s``."""
    from fcdapf_mav.planner.fleet_model import FleetModel
    from fcdapf_mav.planner.sim import simulate

    sc = mission.scenario
    return simulate(sc, algorithm, model=FleetModel(sc.n), t_max_s=t_max_s, surface=surface)

"""Shared helpers for the flight-controller tests: hovering fleets and recorded flights."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from fcdapf_mav.control.api import SP_POS, SP_YAW, Behaviour
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.control.params import ControlParams

DT = 0.002


@pytest.fixture
def hovering() -> Callable[..., Fleet]:
    """Factory: one armed vehicle settled in SETPOINT hover at ``pos`` (m NED), heading ``yaw``."""

    def make(
        pos: tuple[float, float, float] = (0.0, 0.0, -10.0),
        yaw: float = 0.0,
        params: ControlParams | None = None,
        **kwargs: object,
    ) -> Fleet:
        f = Fleet(1, params=params, pos_ned=[pos], yaw_rad=[yaw], **kwargs)  # type: ignore[arg-type]
        f.set_setpoint(0, SP_POS | SP_YAW, pos_ned=np.array(pos), yaw_rad=yaw)
        f.set_behaviour(0, Behaviour.SETPOINT)
        f.arm(0)
        f.step(250)
        return f

    return make


@pytest.fixture
def record() -> Callable[[Fleet, float], dict[str, np.ndarray]]:
    """Factory: fly ``fleet`` for ``seconds``; time (s), state, omega, landed, done every 10 ms."""

    def run(fleet: Fleet, seconds: float, every: int = 5) -> dict[str, np.ndarray]:
        n = round(seconds / (fleet.dt_s * every))
        t0 = fleet.t_s
        t, x, w, landed, done = [], [], [], [], []
        for _ in range(n):
            fleet.step(every)
            t.append(fleet.t_s - t0)
            x.append(fleet.state.copy())
            w.append(fleet.omega.copy())
            landed.append(fleet.landed.copy())
            done.append(fleet.behaviour_done.copy())
        return {
            "t": np.array(t),
            "x": np.array(x),
            "omega": np.array(w),
            "landed": np.array(landed),
            "done": np.array(done),
        }

    return run

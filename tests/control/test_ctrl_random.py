"""Random setpoint and behaviour sequences: always finite, upright, in range, above ground."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fcdapf_mav.control.api import (
    SETPOINT_CONTENT_COMBOS,
    SP_YAW,
    SP_YAW_RATE,
    Behaviour,
)
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.control.params import ControlParams
from fcdapf_mav.model.airframe import Airframe
from fcdapf_mav.state import PHI, THETA, Z

OMEGA_MAX = Airframe().omega_max

coord = st.floats(-60.0, 60.0)
vec3 = st.tuples(coord, coord, st.floats(-60.0, 5.0)).map(np.array)
vel3 = st.tuples(*[st.floats(-25.0, 25.0)] * 3).map(np.array)
acc3 = st.tuples(*[st.floats(-20.0, 20.0)] * 3).map(np.array)

setpoint = st.fixed_dictionaries(
    {
        "content": st.sampled_from(sorted(SETPOINT_CONTENT_COMBOS)),
        "yaw_bits": st.sampled_from([0, SP_YAW, SP_YAW_RATE, SP_YAW | SP_YAW_RATE]),
        "pos_ned": vec3,
        "vel_ned": vel3,
        "acc_ned": acc3,
        "yaw_rad": st.floats(-10.0, 10.0),
        "yaw_rate_rad_s": st.floats(-6.0, 6.0),
    }
)
segment = st.tuples(
    st.one_of(setpoint, st.sampled_from(list(Behaviour))),
    st.floats(0.2, 3.0),  # duration, s
)


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    segments=st.lists(segment, min_size=1, max_size=5),
    acc_hor=st.floats(1.0, 15.0),
    tilt_deg=st.floats(20.0, 60.0),
    start_alt=st.floats(0.0, 30.0),
)
def test_random_sequences_stay_finite_upright_and_in_range(segments, acc_hor, tilt_deg, start_alt):
    params = ControlParams(MPC_ACC_HOR=acc_hor, MPC_TILTMAX_AIR=tilt_deg, RTL_RETURN_ALT=20.0)
    f = Fleet(1, params=params, pos_ned=[[0.0, 0.0, -start_alt]])
    f.arm(0)
    f.set_behaviour(0, Behaviour.HOLD)
    limit = math.radians(tilt_deg + 10.0)
    for item, duration in segments:
        if isinstance(item, Behaviour):
            if item == Behaviour.IDLE:
                f.disarm(0)  # a kill: it falls (maybe tumbling); the sequence ends there
            else:
                f.arm(0)
                f.set_behaviour(0, item)
        else:
            f.set_setpoint(
                0,
                item["content"] | item["yaw_bits"],
                pos_ned=item["pos_ned"],
                vel_ned=item["vel_ned"],
                acc_ned=item["acc_ned"],
                yaw_rad=item["yaw_rad"],
                yaw_rate_rad_s=item["yaw_rate_rad_s"],
            )
            f.arm(0)
            f.set_behaviour(0, Behaviour.SETPOINT)
        for _ in range(round(duration / (5 * f.dt_s))):
            f.step(5)
            x = f.state[0]
            assert np.isfinite(x).all() and np.isfinite(f.energy_j).all()
            assert x[Z] <= 0.0
            assert 0.0 <= f.omega.min() and f.omega.max() <= OMEGA_MAX
            if f.armed[0]:
                tilt = math.acos(max(-1.0, min(1.0, math.cos(x[PHI]) * math.cos(x[THETA]))))
                assert tilt < limit, (math.degrees(tilt), tilt_deg)
        if not f.armed[0]:
            break

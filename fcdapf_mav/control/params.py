"""Flight-controller parameters: one frozen, validated dataclass with PX4 names.

Names and defaults follow PX4 v1.14/1.15 (``mc_pos_control``, ``mc_att_control``,
``mc_rate_control``, ``land_detector``, ``navigator``) wherever PX4 has the parameter. Differences:

* Angles and angular rates are in degrees (deg, deg/s) as in PX4; ``packed()`` converts to radians.
* The rate-loop gains ``MC_*RATE_P/I/D`` and their integrator limits keep PX4's names but are in
  physical units for THIS airframe: the rate PID outputs an angular acceleration (rad/s^2) that the
  controller multiplies by the inertia, so ``P`` is in 1/s, ``I`` in 1/s^2 and ``D`` is
  dimensionless. PX4's numbers are normalised by its actuator scaling and do not transfer.
* ``MPC_TILTMAX_AIR`` defaults to 35 deg (the project's flight envelope), not PX4's 45.

Run-time changes go through ``ControlParams.replace(NAME=value)`` (validated); the compiled kernels
read ``ControlParams.packed()``, laid out by the ``CP_*`` index constants below.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from fcdapf_mav.control.errors import ControlParamError

_DEG = math.pi / 180.0


def _p(default: float, unit: str, lo: float, hi: float, to_si: float = 1.0) -> Any:
    """A parameter field: default, unit text, inclusive range, factor to SI for ``packed()``."""
    return field(default=default, metadata={"unit": unit, "range": (lo, hi), "to_si": to_si})


@dataclass(frozen=True)
class ControlParams:
    """Every tunable of the cascade, the behaviours and the land detector (PX4 names)."""

    # --- position and velocity control (mc_pos_control) -------------------------------------------
    MPC_XY_P: float = _p(0.95, "1/s", 0.0, 10.0)
    """Horizontal position P gain: velocity setpoint (m/s) per metre of position error."""
    MPC_XY_VEL_P_ACC: float = _p(1.8, "1/s", 0.0, 20.0)
    """Horizontal velocity P gain: acceleration (m/s^2) per m/s of velocity error."""
    MPC_XY_VEL_I_ACC: float = _p(0.4, "1/s^2", 0.0, 20.0)
    """Horizontal velocity I gain: acceleration per (m/s x s) of integrated velocity error."""
    MPC_XY_VEL_D_ACC: float = _p(0.2, "-", 0.0, 5.0)
    """Horizontal velocity D gain: acceleration per m/s^2 of measured acceleration."""
    MPC_Z_P: float = _p(1.0, "1/s", 0.0, 10.0)
    """Vertical position P gain: velocity setpoint (m/s) per metre of altitude error."""
    MPC_Z_VEL_P_ACC: float = _p(4.0, "1/s", 0.0, 30.0)
    """Vertical velocity P gain: acceleration (m/s^2) per m/s of velocity error."""
    MPC_Z_VEL_I_ACC: float = _p(2.0, "1/s^2", 0.0, 20.0)
    """Vertical velocity I gain (also absorbs any hover-thrust mismatch)."""
    MPC_Z_VEL_D_ACC: float = _p(0.0, "-", 0.0, 5.0)
    """Vertical velocity D gain on the measured vertical acceleration."""
    MPC_XY_VEL_MAX: float = _p(12.0, "m/s", 0.0, 40.0)
    """Horizontal speed limit for velocity setpoints and position + feed-forward setpoints."""
    MPC_XY_CRUISE: float = _p(5.0, "m/s", 0.0, 40.0)
    """Horizontal speed limit for position setpoints without feed-forward, HOLD and RTL."""
    MPC_Z_VEL_MAX_UP: float = _p(3.0, "m/s", 0.1, 15.0)
    """Climb-rate limit."""
    MPC_Z_VEL_MAX_DN: float = _p(1.0, "m/s", 0.1, 10.0)
    """Descent-rate limit."""
    MPC_ACC_HOR: float = _p(3.0, "m/s^2", 0.1, 15.0)
    """Limit on the norm of the horizontal acceleration setpoint (incl. feed-forward)."""
    MPC_ACC_UP_MAX: float = _p(4.0, "m/s^2", 0.1, 15.0)
    """Limit on the upward acceleration setpoint."""
    MPC_ACC_DOWN_MAX: float = _p(3.0, "m/s^2", 0.1, 9.0)
    """Limit on the downward acceleration setpoint (< g, so thrust stays positive)."""
    MPC_TILTMAX_AIR: float = _p(35.0, "deg", 5.0, 85.0, _DEG)
    """Maximum tilt of the thrust vector from vertical (PX4 default 45; the project flies at 35)."""
    MPC_THR_MIN: float = _p(0.12, "-", 0.0, 0.8)
    """Minimum collective thrust in flight, as a fraction of the airframe's maximum thrust."""
    MPC_THR_MAX: float = _p(1.0, "-", 0.1, 1.0)
    """Maximum collective thrust, as a fraction of the airframe's maximum thrust."""
    MPC_THR_XY_MARG: float = _p(0.3, "-", 0.0, 0.5)
    """Thrust fraction kept for horizontal control when the vertical demand saturates thrust."""
    MPC_YAWRAUTO_MAX: float = _p(45.0, "deg/s", 1.0, 360.0, _DEG)
    """Limit on the yaw rate produced by a yaw-angle error (PX4 applies it in AUTO modes only)."""
    # --- attitude control (mc_att_control) --------------------------------------------------------
    MC_ROLL_P: float = _p(6.5, "1/s", 0.0, 30.0)
    """Roll attitude P gain: roll-rate setpoint (rad/s) per rad of attitude error."""
    MC_PITCH_P: float = _p(6.5, "1/s", 0.0, 30.0)
    """Pitch attitude P gain."""
    MC_YAW_P: float = _p(2.8, "1/s", 0.0, 30.0)
    """Yaw attitude P gain."""
    MC_YAW_WEIGHT: float = _p(0.4, "-", 0.0, 1.0)
    """Share of the yaw error corrected by the full-attitude law (PX4's yaw de-prioritisation)."""
    MC_ROLLRATE_MAX: float = _p(220.0, "deg/s", 1.0, 1800.0, _DEG)
    """Roll-rate setpoint limit."""
    MC_PITCHRATE_MAX: float = _p(220.0, "deg/s", 1.0, 1800.0, _DEG)
    """Pitch-rate setpoint limit."""
    MC_YAWRATE_MAX: float = _p(200.0, "deg/s", 1.0, 1800.0, _DEG)
    """Yaw-rate setpoint limit (also bounds yaw-rate setpoints from the user)."""
    # --- body-rate control (mc_rate_control), physical units for this airframe --------------------
    MC_ROLLRATE_P: float = _p(25.0, "1/s", 0.0, 500.0)
    """Roll-rate P gain: angular acceleration (rad/s^2) per rad/s of rate error."""
    MC_ROLLRATE_I: float = _p(30.0, "1/s^2", 0.0, 2000.0)
    """Roll-rate I gain."""
    MC_ROLLRATE_D: float = _p(0.0, "-", 0.0, 5.0)
    """Roll-rate D gain on the measured angular acceleration."""
    MC_RR_INT_LIM: float = _p(20.0, "rad/s^2", 0.0, 1000.0)
    """Roll-rate integrator limit."""
    MC_PITCHRATE_P: float = _p(25.0, "1/s", 0.0, 500.0)
    """Pitch-rate P gain."""
    MC_PITCHRATE_I: float = _p(30.0, "1/s^2", 0.0, 2000.0)
    """Pitch-rate I gain."""
    MC_PITCHRATE_D: float = _p(0.0, "-", 0.0, 5.0)
    """Pitch-rate D gain on the measured angular acceleration."""
    MC_PR_INT_LIM: float = _p(20.0, "rad/s^2", 0.0, 1000.0)
    """Pitch-rate integrator limit."""
    MC_YAWRATE_P: float = _p(8.0, "1/s", 0.0, 500.0)
    """Yaw-rate P gain."""
    MC_YAWRATE_I: float = _p(4.0, "1/s^2", 0.0, 2000.0)
    """Yaw-rate I gain."""
    MC_YAWRATE_D: float = _p(0.0, "-", 0.0, 5.0)
    """Yaw-rate D gain on the measured angular acceleration."""
    MC_YR_INT_LIM: float = _p(2.0, "rad/s^2", 0.0, 1000.0)
    """Yaw-rate integrator limit."""
    # --- takeoff, land, return (navigator / flight tasks) -----------------------------------------
    MPC_TKO_SPEED: float = _p(1.5, "m/s", 0.1, 15.0)
    """Climb rate of the TAKEOFF behaviour (<= MPC_Z_VEL_MAX_UP)."""
    MPC_LAND_SPEED: float = _p(0.7, "m/s", 0.1, 10.0)
    """Final descent rate of LAND, below MPC_LAND_ALT2 (<= MPC_Z_VEL_MAX_DN)."""
    MPC_LAND_ALT1: float = _p(10.0, "m", 0.0, 1000.0)
    """Above this height LAND descends at MPC_Z_VEL_MAX_DN; below it the rate blends down."""
    MPC_LAND_ALT2: float = _p(5.0, "m", 0.0, 1000.0)
    """Below this height LAND descends at MPC_LAND_SPEED (<= MPC_LAND_ALT1)."""
    MIS_TAKEOFF_ALT: float = _p(2.5, "m", 0.3, 1000.0)
    """Default TAKEOFF height above ground."""
    RTL_RETURN_ALT: float = _p(60.0, "m", 0.5, 1000.0)
    """RTL climbs to this height above ground (if lower) before flying home."""
    NAV_ACC_RAD: float = _p(10.0, "m", 0.05, 200.0)
    """Horizontal acceptance radius: RTL starts its descent this close to home."""
    NAV_MC_ALT_RAD: float = _p(0.8, "m", 0.05, 20.0)
    """Altitude acceptance radius: TAKEOFF is done and RTL's climb ends this close to target."""
    # --- land detector (land_detector, multicopter) -----------------------------------------------
    LNDMC_Z_VEL_MAX: float = _p(0.5, "m/s", 0.01, 5.0)
    """Landed only while the vertical speed is below this."""
    LNDMC_XY_VEL_MAX: float = _p(1.5, "m/s", 0.01, 10.0)
    """Landed only while the horizontal speed is below this."""
    LNDMC_ROT_MAX: float = _p(20.0, "deg/s", 0.1, 360.0, _DEG)
    """Landed only while the body-rate norm is below this."""
    LNDMC_TRIG_TIME: float = _p(1.0, "s", 0.0, 10.0)
    """The landed conditions must hold this long."""
    LNDMC_LOW_T_THR: float = _p(0.3, "-", 0.0, 1.0)
    """Low thrust for the land detector: below MPC_THR_MIN + this x (hover - MPC_THR_MIN)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            lo, hi = f.metadata["range"]
            unit = f.metadata["unit"]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ControlParamError(f.name, value, f"a number in [{lo}, {hi}] {unit}")
            if not math.isfinite(value) or not lo <= value <= hi:
                raise ControlParamError(f.name, value, f"a finite number in [{lo}, {hi}] {unit}")
        self._check_order("MPC_XY_CRUISE", "MPC_XY_VEL_MAX")
        self._check_order("MPC_TKO_SPEED", "MPC_Z_VEL_MAX_UP")
        self._check_order("MPC_LAND_SPEED", "MPC_Z_VEL_MAX_DN")
        self._check_order("MPC_LAND_ALT2", "MPC_LAND_ALT1")
        if self.MPC_THR_MIN >= self.MPC_THR_MAX:
            raise ControlParamError(
                "MPC_THR_MIN", self.MPC_THR_MIN, f"< MPC_THR_MAX = {self.MPC_THR_MAX}"
            )

    def _check_order(self, small: str, large: str) -> None:
        a, b = getattr(self, small), getattr(self, large)
        if a > b:
            raise ControlParamError(small, a, f"<= {large} = {b}")

    # --- access -------------------------------------------------------------------------------
    @classmethod
    def names(cls) -> list[str]:
        """All parameter names, in packing order."""
        return [f.name for f in fields(cls)]

    @classmethod
    def unit(cls, name: str) -> str:
        """Unit text of parameter ``name``."""
        return _field(name).metadata["unit"]

    @classmethod
    def bounds(cls, name: str) -> tuple[float, float]:
        """Inclusive valid range of parameter ``name``."""
        return _field(name).metadata["range"]

    def get(self, name: str) -> float:
        """Value of parameter ``name`` (in its documented unit); unknown names raise."""
        _field(name)
        return float(getattr(self, name))

    def replace(self, **changes: float) -> ControlParams:
        """A validated copy with ``changes`` applied; unknown names raise ``ControlParamError``."""
        for name in changes:
            _field(name)
        return dataclasses.replace(self, **{k: _as_float(k, v) for k, v in changes.items()})

    def packed(self) -> np.ndarray:
        """Parameters as a float64 vector (N_CP,) in SI units (angles in rad) for the kernels."""
        out = np.empty(N_CP, dtype=np.float64)
        for i, f in enumerate(fields(self)):
            out[i] = float(getattr(self, f.name)) * f.metadata["to_si"]
        out[CP_LAYOUT] = LAYOUT_ID
        return out

    def as_dict(self) -> dict[str, float]:
        """Name -> value in the documented units."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def _field(name: str) -> dataclasses.Field[Any]:
    f = _FIELDS.get(name)
    if f is None:
        raise ControlParamError(name, "<unknown>", f"one of {sorted(_FIELDS)}")
    return f


def _as_float(name: str, value: Any) -> Any:
    # Keep wrong types as they are so __post_init__ reports them; accept numpy scalars.
    if isinstance(value, np.generic) and not isinstance(value, np.bool_):
        return float(value)
    return value


_FIELDS = {f.name: f for f in fields(ControlParams)}

# --- packed layout (index = field order; checked below) -------------------------------------------
CP_MPC_XY_P = 0
CP_MPC_XY_VEL_P_ACC = 1
CP_MPC_XY_VEL_I_ACC = 2
CP_MPC_XY_VEL_D_ACC = 3
CP_MPC_Z_P = 4
CP_MPC_Z_VEL_P_ACC = 5
CP_MPC_Z_VEL_I_ACC = 6
CP_MPC_Z_VEL_D_ACC = 7
CP_MPC_XY_VEL_MAX = 8
CP_MPC_XY_CRUISE = 9
CP_MPC_Z_VEL_MAX_UP = 10
CP_MPC_Z_VEL_MAX_DN = 11
CP_MPC_ACC_HOR = 12
CP_MPC_ACC_UP_MAX = 13
CP_MPC_ACC_DOWN_MAX = 14
CP_MPC_TILTMAX_AIR = 15
CP_MPC_THR_MIN = 16
CP_MPC_THR_MAX = 17
CP_MPC_THR_XY_MARG = 18
CP_MPC_YAWRAUTO_MAX = 19
CP_MC_ROLL_P = 20
CP_MC_PITCH_P = 21
CP_MC_YAW_P = 22
CP_MC_YAW_WEIGHT = 23
CP_MC_ROLLRATE_MAX = 24
CP_MC_PITCHRATE_MAX = 25
CP_MC_YAWRATE_MAX = 26
CP_MC_ROLLRATE_P = 27
CP_MC_ROLLRATE_I = 28
CP_MC_ROLLRATE_D = 29
CP_MC_RR_INT_LIM = 30
CP_MC_PITCHRATE_P = 31
CP_MC_PITCHRATE_I = 32
CP_MC_PITCHRATE_D = 33
CP_MC_PR_INT_LIM = 34
CP_MC_YAWRATE_P = 35
CP_MC_YAWRATE_I = 36
CP_MC_YAWRATE_D = 37
CP_MC_YR_INT_LIM = 38
CP_MPC_TKO_SPEED = 39
CP_MPC_LAND_SPEED = 40
CP_MPC_LAND_ALT1 = 41
CP_MPC_LAND_ALT2 = 42
CP_MIS_TAKEOFF_ALT = 43
CP_RTL_RETURN_ALT = 44
CP_NAV_ACC_RAD = 45
CP_NAV_MC_ALT_RAD = 46
CP_LNDMC_Z_VEL_MAX = 47
CP_LNDMC_XY_VEL_MAX = 48
CP_LNDMC_ROT_MAX = 49
CP_LNDMC_TRIG_TIME = 50
CP_LNDMC_LOW_T_THR = 51
CP_LAYOUT = 52
"""Last slot: ``LAYOUT_ID``, so a kernel compiled against another layout can tell (stale cache)."""
N_CP = 53


def _layout_id() -> float:
    # A small integer (exact in float64) that changes whenever a name or its position changes.
    text = ",".join(ControlParams.names())
    h = 0
    for ch in text:
        h = (h * 131 + ord(ch)) % 1_000_003
    return float(h)


LAYOUT_ID = _layout_id()

_by_index = {v: k[3:] for k, v in globals().items() if k.startswith("CP_") and k != "CP_LAYOUT"}
if [_by_index.get(i) for i in range(len(_FIELDS))] != ControlParams.names() or N_CP != len(
    _FIELDS
) + 1:  # pragma: no cover - a programming error, caught at import
    raise RuntimeError("fcdapf_mav.control.params: CP_* constants do not match the field order")
del _by_index

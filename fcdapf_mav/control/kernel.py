"""Fused fleet step: behaviours, cascade, saturation, RK4, ground contact, land detector, energy.

``fleet_step`` advances all N vehicles by ``n_steps`` physics steps in one compiled call. Vehicles
do not interact within a call (setpoints and behaviours are constant during it), so the loop runs
vehicle-outer, step-inner: one vehicle's state stays in cache for the whole call. Nothing is
allocated per step.

Ground model: flat ground at ``z = 0`` (NED) for every vehicle. After each RK4 step a vehicle at or
below the ground is put on it; unless it is already climbing it rests there: velocity, body rates,
roll and pitch are zeroed (yaw is kept), so a landed vehicle sits still.

Stale-cache guard: numba's on-disk cache only watches the file of the cached function, not the
modules it compiles in (the model's RK4, the cascade, the constant layouts). Only ``fleet_step`` is
cached; everything it calls is compiled from source with it. ``DEPS_STAMP`` hashes those sources
at import; it is frozen into the compiled code, and ``fleet_step`` returns ``STATUS_STALE`` when
the caller's stamp differs, so the caller recompiles it.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit

from fcdapf_mav import state as _state_module
from fcdapf_mav.control import api, cascade, params
from fcdapf_mav.control.api import SP_ACC, SP_POS, SP_VEL, SP_YAW, SP_YAW_RATE
from fcdapf_mav.control.cascade import (
    E_AX,
    E_AY,
    E_AZ,
    E_PX,
    E_PY,
    E_PZ,
    E_VDN_MAX,
    E_VUP_MAX,
    E_VX,
    E_VXY_MAX,
    E_VY,
    E_VZ,
    E_YAW,
    E_YAWRATE,
    EF_ACC,
    EF_POS_XY,
    EF_POS_Z,
    EF_VEL_XY,
    EF_VEL_Z,
    EF_YAWRATE,
    N_CASCADE,
    NE,
    control_update,
    vertical_velocity_setpoint,
    wrap_pi,
)
from fcdapf_mav.control.params import (
    CP_LAYOUT,
    CP_LNDMC_LOW_T_THR,
    CP_LNDMC_ROT_MAX,
    CP_LNDMC_TRIG_TIME,
    CP_LNDMC_XY_VEL_MAX,
    CP_LNDMC_Z_VEL_MAX,
    CP_MC_YAWRATE_MAX,
    CP_MPC_LAND_ALT1,
    CP_MPC_LAND_ALT2,
    CP_MPC_LAND_SPEED,
    CP_MPC_THR_MIN,
    CP_MPC_TKO_SPEED,
    CP_MPC_XY_CRUISE,
    CP_MPC_XY_VEL_MAX,
    CP_MPC_Z_VEL_MAX_DN,
    CP_MPC_Z_VEL_MAX_UP,
    CP_NAV_ACC_RAD,
    CP_NAV_MC_ALT_RAD,
    LAYOUT_ID,
    N_CP,
)
from fcdapf_mav.model import airframe, dynamics
from fcdapf_mav.model.airframe import N_PACKED, PK_B, PK_G, PK_K, PK_MASS, PK_WMAX
from fcdapf_mav.state import NX, PHI, THETA, VD, VE, VN, P, Q, R, X, Y, Z

# --- user setpoint rows (fleet array (N, NSP) float64) --------------------------------------------
SPI_PX, SPI_PY, SPI_PZ = 0, 1, 2  # m NED
SPI_VX, SPI_VY, SPI_VZ = 3, 4, 5  # m/s NED
SPI_AX, SPI_AY, SPI_AZ = 6, 7, 8  # m/s^2 NED
SPI_YAW = 9  # rad
SPI_YAWRATE = 10  # rad/s
NSP = 11

# --- fleet-kernel slots of the per-vehicle controller memory, after the cascade's -----------------
C_YAW_SP = N_CASCADE + 0  # yaw setpoint held / integrated, rad
C_TGT_X = N_CASCADE + 1  # behaviour target (hold point, takeoff point, land point), m NED
C_TGT_Y = N_CASCADE + 2
C_TGT_Z = N_CASCADE + 3
C_TGT_ALT = N_CASCADE + 4  # RTL cruise height above ground, m
C_PHASE = N_CASCADE + 5  # RTL phase: RTL_CLIMB, RTL_RETURN, RTL_LAND
C_LAND_TIMER = N_CASCADE + 6  # how long the landed conditions have held, s
C_CTRL_COUNT = N_CASCADE + 7  # physics steps until the next control update
C_CONTACT = N_CASCADE + 8  # 1 while resting on the ground
NCTL = N_CASCADE + 9

RTL_CLIMB, RTL_RETURN, RTL_LAND = 0.0, 1.0, 2.0

STATUS_OK = -1
STATUS_STALE = -2
"""The compiled code was built against other sources (stale numba cache): recompile."""
STATUS_LAYOUT = -3
"""Packed parameter vectors of the wrong length or layout."""
# status >= 0: index of a vehicle whose state or rotor command was non-finite (step not integrated)

_B_IDLE = int(api.Behaviour.IDLE)
_B_SETPOINT = int(api.Behaviour.SETPOINT)
_B_TAKEOFF = int(api.Behaviour.TAKEOFF)
_B_HOLD = int(api.Behaviour.HOLD)
_B_LAND = int(api.Behaviour.LAND)
_B_RTL = int(api.Behaviour.RTL)

_MODE_OFF = 0  # rotors stopped
_MODE_SPOOL = 1  # landed at the end of LAND/RTL: minimum thrust, no torque
_MODE_FLY = 2


def _deps_stamp() -> int:
    h = hashlib.sha256()
    for module in (api, cascade, params, airframe, dynamics, _state_module):
        h.update(Path(module.__file__).read_bytes())  # type: ignore[arg-type]
    return int.from_bytes(h.digest()[:6], "little")


DEPS_STAMP = _deps_stamp()
"""Hash of the sources this kernel inlines; compiled in as a constant (see module docstring)."""

# The model's RK4, compiled afresh from its Python source into this kernel (inlined, so that the
# stamp above covers it, rather than called through dynamics.py's own dispatcher).
_rk4_into = njit(error_model="numpy", inline="always")(dynamics.rk4_into.py_func)


@njit(error_model="numpy", inline="always")
def land_descent_rate(height_m: float, cp) -> float:
    """LAND descent rate (m/s) at ``height_m`` above ground: PX4's two-stage profile."""
    alt1 = cp[CP_MPC_LAND_ALT1]
    alt2 = cp[CP_MPC_LAND_ALT2]
    slow = cp[CP_MPC_LAND_SPEED]
    fast = cp[CP_MPC_Z_VEL_MAX_DN]
    if height_m <= alt2:
        return slow
    if height_m >= alt1:
        return fast
    return slow + (fast - slow) * (height_m - alt2) / (alt1 - alt2)


@njit(error_model="numpy", inline="always")
def _hold_setpoint(ctl, cp, esp) -> int:
    esp[E_PX] = ctl[C_TGT_X]
    esp[E_PY] = ctl[C_TGT_Y]
    esp[E_PZ] = ctl[C_TGT_Z]
    esp[E_VXY_MAX] = cp[CP_MPC_XY_CRUISE]
    return EF_POS_XY | EF_POS_Z


@njit(error_model="numpy", inline="always")
def _land_setpoint(x, north: float, east: float, cp, esp) -> int:
    esp[E_PX] = north
    esp[E_PY] = east
    esp[E_VX] = 0.0
    esp[E_VY] = 0.0
    esp[E_VZ] = land_descent_rate(-x[Z], cp)
    esp[E_VXY_MAX] = cp[CP_MPC_XY_CRUISE]
    return EF_POS_XY | EF_VEL_Z


@njit(error_model="numpy", inline="always")
def behaviour_setpoint(
    beh: int, x, spf: int, sp, home, ctl, cp, dt_s: float, landed: bool, esp
) -> tuple:  # fmt: skip
    """Effective setpoint of one vehicle for one control update.

    Fills ``esp`` and returns ``(ef, mode, done)``: the ``EF_*`` bits, the rotor mode and whether
    the behaviour has reached its goal (TAKEOFF at altitude, LAND/RTL landed).
    """
    esp[E_VUP_MAX] = cp[CP_MPC_Z_VEL_MAX_UP]
    esp[E_VDN_MAX] = cp[CP_MPC_Z_VEL_MAX_DN]
    esp[E_YAWRATE] = 0.0
    done = False
    if beh == _B_IDLE:
        return 0, _MODE_OFF, False
    if beh == _B_SETPOINT and (spf & (SP_POS | SP_VEL | SP_ACC)) != 0:
        ef = 0
        if spf & SP_POS:
            ef |= EF_POS_XY | EF_POS_Z
            esp[E_PX] = sp[SPI_PX]
            esp[E_PY] = sp[SPI_PY]
            esp[E_PZ] = sp[SPI_PZ]
        if spf & SP_VEL:
            ef |= EF_VEL_XY | EF_VEL_Z
            esp[E_VX] = sp[SPI_VX]
            esp[E_VY] = sp[SPI_VY]
            esp[E_VZ] = sp[SPI_VZ]
        if spf & SP_ACC:
            ef |= EF_ACC
            esp[E_AX] = sp[SPI_AX]
            esp[E_AY] = sp[SPI_AY]
            esp[E_AZ] = sp[SPI_AZ]
        pos_only = (spf & SP_POS) != 0 and (spf & SP_VEL) == 0
        esp[E_VXY_MAX] = cp[CP_MPC_XY_CRUISE] if pos_only else cp[CP_MPC_XY_VEL_MAX]
        lim = cp[CP_MC_YAWRATE_MAX]
        if spf & SP_YAW:
            ctl[C_YAW_SP] = sp[SPI_YAW]
        if spf & SP_YAW_RATE:
            rate = min(max(sp[SPI_YAWRATE], -lim), lim)
            if (spf & SP_YAW) == 0:
                ctl[C_YAW_SP] = wrap_pi(ctl[C_YAW_SP] + rate * dt_s)
            esp[E_YAWRATE] = rate
            ef |= EF_YAWRATE
        esp[E_YAW] = ctl[C_YAW_SP]
        return ef, _MODE_FLY, False
    esp[E_YAW] = ctl[C_YAW_SP]
    if beh == _B_SETPOINT or beh == _B_HOLD:
        return _hold_setpoint(ctl, cp, esp), _MODE_FLY, False
    if beh == _B_TAKEOFF:
        ef = _hold_setpoint(ctl, cp, esp)
        esp[E_VUP_MAX] = cp[CP_MPC_TKO_SPEED]
        done = abs(x[Z] - ctl[C_TGT_Z]) < cp[CP_NAV_MC_ALT_RAD]
        return ef, _MODE_FLY, done
    if beh == _B_LAND:
        if landed:
            return 0, _MODE_SPOOL, True
        return _land_setpoint(x, ctl[C_TGT_X], ctl[C_TGT_Y], cp, esp), _MODE_FLY, False
    if beh == _B_RTL:
        phase = ctl[C_PHASE]
        if phase == RTL_CLIMB:
            if abs(-x[Z] - ctl[C_TGT_ALT]) < cp[CP_NAV_MC_ALT_RAD]:
                phase = RTL_RETURN
        if phase == RTL_RETURN:
            dn = home[0] - x[X]
            de = home[1] - x[Y]
            if dn * dn + de * de < cp[CP_NAV_ACC_RAD] * cp[CP_NAV_ACC_RAD]:
                phase = RTL_LAND
        ctl[C_PHASE] = phase
        if phase == RTL_CLIMB:
            esp[E_PX] = ctl[C_TGT_X]
            esp[E_PY] = ctl[C_TGT_Y]
            esp[E_PZ] = -ctl[C_TGT_ALT]
            esp[E_VXY_MAX] = cp[CP_MPC_XY_CRUISE]
            return EF_POS_XY | EF_POS_Z, _MODE_FLY, False
        if phase == RTL_RETURN:
            esp[E_PX] = home[0]
            esp[E_PY] = home[1]
            esp[E_PZ] = -ctl[C_TGT_ALT]
            esp[E_VXY_MAX] = cp[CP_MPC_XY_CRUISE]
            return EF_POS_XY | EF_POS_Z, _MODE_FLY, False
        if landed:
            return 0, _MODE_SPOOL, True
        return _land_setpoint(x, home[0], home[1], cp, esp), _MODE_FLY, False
    return 0, _MODE_OFF, False


@njit(error_model="numpy", inline="always")
def wants_down(x, ef: int, esp, cp) -> bool:
    """Whether the effective setpoint asks a vehicle on the ground to go (or stay) down."""
    if ef & (EF_POS_Z | EF_VEL_Z):
        return vertical_velocity_setpoint(x, ef, esp, cp) > 0.0
    if ef & EF_ACC:
        return esp[E_AZ] > 0.0
    return True


@njit(error_model="numpy", inline="always")
def _land_detect(x, ctl, cp, ap, thrust: float, dt_s: float, armed: bool, landed: bool) -> bool:
    # PX4 MulticopterLandDetector, simplified: ground contact is known exactly here, so "landed"
    # is contact + low speeds + low thrust for LNDMC_TRIG_TIME; leaving the ground clears it.
    contact = ctl[C_CONTACT] > 0.0
    if not contact:
        ctl[C_LAND_TIMER] = 0.0
        return False
    if not armed:
        ctl[C_LAND_TIMER] = 0.0
        return True
    t_full = 4.0 * ap[PK_B] * ap[PK_WMAX] * ap[PK_WMAX]
    t_min = cp[CP_MPC_THR_MIN] * t_full
    t_hover = ap[PK_MASS] * ap[PK_G]
    low_thrust = thrust <= t_min + cp[CP_LNDMC_LOW_T_THR] * (t_hover - t_min)
    vxy = math.sqrt(x[VN] * x[VN] + x[VE] * x[VE])
    rot = math.sqrt(x[P] * x[P] + x[Q] * x[Q] + x[R] * x[R])
    still = (
        abs(x[VD]) < cp[CP_LNDMC_Z_VEL_MAX]
        and vxy < cp[CP_LNDMC_XY_VEL_MAX]
        and rot < cp[CP_LNDMC_ROT_MAX]
    )
    if still and low_thrust:
        ctl[C_LAND_TIMER] += dt_s
        if ctl[C_LAND_TIMER] >= cp[CP_LNDMC_TRIG_TIME]:
            return True
    else:
        ctl[C_LAND_TIMER] = 0.0
    return landed


@njit(error_model="numpy", inline="always")
def _ground_contact(x, ctl) -> None:
    if x[Z] < 0.0:
        ctl[C_CONTACT] = 0.0
        return
    x[Z] = 0.0
    if x[VD] < 0.0:  # leaving the ground this step
        ctl[C_CONTACT] = 0.0
        return
    x[VN] = 0.0
    x[VE] = 0.0
    x[VD] = 0.0
    x[PHI] = 0.0
    x[THETA] = 0.0
    x[P] = 0.0
    x[Q] = 0.0
    x[R] = 0.0
    ctl[C_CONTACT] = 1.0


@njit(cache=True, error_model="numpy")
def fleet_step(
    x, omega, power_w, energy_j, armed, landed, behaviour, done, sp_flags, sp, home, ctl,
    cp, ap, dt_s: float, ctrl_div: int, n_steps: int, stamp: int,
) -> int:  # fmt: skip
    """Advance every vehicle by ``n_steps`` physics steps of ``dt_s`` s, in place.

    Arrays (N = fleet size): ``x`` (N, 12) state; ``omega`` (N, 4) rotor speeds rad/s; ``power_w``,
    ``energy_j`` (N,); ``armed``, ``landed``, ``done`` (N,) bool; ``behaviour``, ``sp_flags`` (N,)
    int64; ``sp`` (N, NSP) user setpoints; ``home`` (N, 3) m NED; ``ctl`` (N, NCTL) controller
    memory; ``cp`` (N, N_CP) packed ControlParams per vehicle; ``ap`` packed Airframe (shared).
    The controller runs every
    ``ctrl_div`` physics steps and holds the rotor speeds in between.

    Returns ``STATUS_OK``, ``STATUS_STALE``, ``STATUS_LAYOUT``, or the index (>= 0) of the first
    vehicle whose state or command was non-finite; that vehicle is left as it was before that step
    and the others are advanced.
    """
    if stamp != DEPS_STAMP:
        return STATUS_STALE
    n = x.shape[0]
    if cp.shape[0] != n or cp.shape[1] != N_CP or ap.shape[0] != N_PACKED:
        return STATUS_LAYOUT
    if x.shape[1] != NX or ctl.shape[1] != NCTL or sp.shape[1] != NSP:
        return STATUS_LAYOUT
    for i in range(n):
        if cp[i, CP_LAYOUT] != LAYOUT_ID:
            return STATUS_LAYOUT
    dt_ctrl = dt_s * ctrl_div
    k = ap[PK_K]
    b = ap[PK_B]
    t_full = 4.0 * b * ap[PK_WMAX] * ap[PK_WMAX]
    work = np.empty((5, NX))
    s = np.empty(4)
    esp = np.zeros(NE)
    status = STATUS_OK
    for i in range(n):
        xi = x[i]
        ci = ctl[i]
        finite = True
        for j in range(NX):
            if not math.isfinite(xi[j]):
                finite = False
        if not finite:
            if status == STATUS_OK:
                status = i
            continue
        spi = sp[i]
        homei = home[i]
        cpi = cp[i]
        for j in range(4):
            s[j] = omega[i, j] * omega[i, j]
        thrust = ci[cascade.C_THRUST]
        pw = power_w[i]
        for _ in range(n_steps):
            if ci[C_CTRL_COUNT] <= 0.0:
                ci[C_CTRL_COUNT] = ctrl_div
                beh = behaviour[i]
                if not armed[i]:
                    mode = _MODE_OFF
                    ef = 0
                    done_now = False
                else:
                    ef, mode, done_now = behaviour_setpoint(
                        beh, xi, sp_flags[i], spi, homei, ci, cpi, dt_ctrl, landed[i], esp
                    )
                if done_now:
                    done[i] = True
                if mode == _MODE_FLY and ci[C_CONTACT] > 0.0 and wants_down(xi, ef, esp, cpi):
                    # PX4 "maybe landed": on the ground and commanded down -> minimum thrust and
                    # cleared integrators, so the land detector sees low thrust
                    mode = _MODE_SPOOL
                    for j in range(cascade.C_RINT_R + 1):
                        ci[j] = 0.0
                if mode == _MODE_FLY:
                    thrust = control_update(
                        xi, ef, esp, cpi, ap, ci, dt_ctrl, ci[C_CONTACT] > 0.0, s
                    )
                elif mode == _MODE_SPOOL:
                    thrust = cpi[CP_MPC_THR_MIN] * t_full
                    for j in range(4):
                        s[j] = thrust / (4.0 * b)
                    ci[cascade.C_THRUST] = thrust
                    ci[cascade.C_HAVE_PREV] = 0.0
                else:
                    thrust = 0.0
                    for j in range(4):
                        s[j] = 0.0
                    ci[cascade.C_THRUST] = 0.0
                    ci[cascade.C_HAVE_PREV] = 0.0
                if not (
                    math.isfinite(s[0])
                    and math.isfinite(s[1])
                    and math.isfinite(s[2])
                    and math.isfinite(s[3])
                ):
                    if status == STATUS_OK:
                        status = i
                    break
                pw = 0.0
                for j in range(4):
                    w = math.sqrt(s[j])
                    omega[i, j] = w
                    pw += k * w * w * w
            ci[C_CTRL_COUNT] -= 1.0
            _rk4_into(xi, s, ap, dt_s, work)
            _ground_contact(xi, ci)
            landed[i] = _land_detect(xi, ci, cpi, ap, thrust, dt_s, armed[i], landed[i])
            energy_j[i] += pw * dt_s
        power_w[i] = pw
    return status


__all__ = [
    "DEPS_STAMP",
    "NCTL",
    "NSP",
    "STATUS_LAYOUT",
    "STATUS_OK",
    "STATUS_STALE",
    "behaviour_setpoint",
    "fleet_step",
    "land_descent_rate",
]

"""The compiled flight-control cascade of one vehicle, after PX4's multicopter controllers.

position P -> velocity PID (+ feed-forward, anti-windup) -> acceleration -> thrust vector (tilt and
thrust limited, vertical priority) -> attitude setpoint (thrust direction + yaw) -> quaternion
attitude P with yaw de-prioritisation -> body-rate PID -> torques -> rotor speeds by inverting the
plus-form mixing of eqs (10)-(12) with roll/pitch winning over yaw.

References (PX4 v1.14 ``src/modules``): ``mc_pos_control/PositionControl/PositionControl.cpp``
(``_positionControl``, ``_velocityControl``, ``_accelerationControl``), ``ControlMath.cpp``
(``constrainXY``, ``bodyzToAttitude``), ``mc_att_control/AttitudeControl/AttitudeControl.cpp``,
``lib/rate_control/rate_control.cpp``. The equations as implemented are in docs/controller.md.

Everything here is scalar numba code on one vehicle: no allocation, no Python objects. Vectors are
passed as tuples or as 1-D views. Units: SI, angles in rad, NED frame, body frame FRD.

Why this module is over 450 lines: it is PX4's controller chain, from the position error to the
rotor speeds, in the order docs/controller.md derives it; each stage feeds the next one's state
in the same scalar variables, so a split would only part what is read together.

Not cached on disk on purpose: numba's cache would only notice edits of this file, not of the
constant layouts it uses (params.py, airframe.py). The one cached function is
``kernel.fleet_step``, which compiles all of this in and guards its cache with a source stamp.
"""

from __future__ import annotations

import math

from numba import njit

from fcdapf_mav.control.params import (
    CP_MC_PITCH_P,
    CP_MC_PITCHRATE_D,
    CP_MC_PITCHRATE_I,
    CP_MC_PITCHRATE_MAX,
    CP_MC_PITCHRATE_P,
    CP_MC_PR_INT_LIM,
    CP_MC_ROLL_P,
    CP_MC_ROLLRATE_D,
    CP_MC_ROLLRATE_I,
    CP_MC_ROLLRATE_MAX,
    CP_MC_ROLLRATE_P,
    CP_MC_RR_INT_LIM,
    CP_MC_YAW_P,
    CP_MC_YAW_WEIGHT,
    CP_MC_YAWRATE_D,
    CP_MC_YAWRATE_I,
    CP_MC_YAWRATE_MAX,
    CP_MC_YAWRATE_P,
    CP_MC_YR_INT_LIM,
    CP_MPC_ACC_DOWN_MAX,
    CP_MPC_ACC_HOR,
    CP_MPC_ACC_UP_MAX,
    CP_MPC_THR_MAX,
    CP_MPC_THR_MIN,
    CP_MPC_THR_XY_MARG,
    CP_MPC_TILTMAX_AIR,
    CP_MPC_XY_P,
    CP_MPC_XY_VEL_D_ACC,
    CP_MPC_XY_VEL_I_ACC,
    CP_MPC_XY_VEL_P_ACC,
    CP_MPC_YAWRAUTO_MAX,
    CP_MPC_Z_P,
    CP_MPC_Z_VEL_D_ACC,
    CP_MPC_Z_VEL_I_ACC,
    CP_MPC_Z_VEL_P_ACC,
)
from fcdapf_mav.model.airframe import (
    PK_ARM,
    PK_B,
    PK_G,
    PK_JXX,
    PK_JYY,
    PK_JZZ,
    PK_K,
    PK_MASS,
    PK_WMAX,
)
from fcdapf_mav.state import PHI, PSI, THETA, VD, VE, VN, P, Q, R, X, Y, Z

# --- effective setpoint handed from the behaviours to the cascade ---------------------------------
# Bits of ``ef`` say which parts of ``esp`` (float64 (NE,)) are used.
EF_POS_XY = 1
EF_POS_Z = 2
EF_VEL_XY = 4
EF_VEL_Z = 8
EF_ACC = 16
EF_YAWRATE = 32
"""``esp[E_YAWRATE]`` is a yaw-rate feed-forward (rad/s, about world down)."""

E_PX, E_PY, E_PZ = 0, 1, 2  # position setpoint, m NED
E_VX, E_VY, E_VZ = 3, 4, 5  # velocity setpoint or feed-forward, m/s NED
E_AX, E_AY, E_AZ = 6, 7, 8  # acceleration feed-forward, m/s^2 NED
E_YAW = 9  # yaw setpoint, rad
E_YAWRATE = 10  # yaw-rate feed-forward, rad/s
E_VXY_MAX = 11  # horizontal speed limit, m/s
E_VUP_MAX = 12  # climb-rate limit, m/s
E_VDN_MAX = 13  # descent-rate limit, m/s
NE = 14

# --- controller memory of one vehicle (a row of the fleet's (N, NCTL) float64 array) --------------
C_VINT_X, C_VINT_Y, C_VINT_Z = 0, 1, 2  # velocity integrators, m/s^2 (PX4 integrates I x error)
C_RINT_P, C_RINT_Q, C_RINT_R = 3, 4, 5  # rate integrators, rad/s^2
C_VPREV_X, C_VPREV_Y, C_VPREV_Z = 6, 7, 8  # velocity at the previous control update, m/s
C_WPREV_P, C_WPREV_Q, C_WPREV_R = 9, 10, 11  # body rates at the previous control update, rad/s
C_THRUST = 12  # collective thrust commanded at the last update, N
C_HAVE_PREV = 13  # 1 once C_VPREV/C_WPREV hold a measurement (else the D terms are zero)
N_CASCADE = 14
"""Slots the cascade owns; the fleet kernel appends its own after these."""

_I_FACTOR_RATE = math.radians(400.0)  # PX4 rate_control: I gain fades for errors near 400 deg/s


@njit(error_model="numpy")
def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


@njit(error_model="numpy")
def wrap_pi(a: float) -> float:
    """Angle ``a`` (rad) wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(error_model="numpy")
def constrain_xy(v0x: float, v0y: float, v1x: float, v1y: float, vmax: float) -> tuple:
    """PX4 ControlMath::constrainXY: ``v0 + v1`` limited to norm ``vmax``, ``v0`` has priority.

    If ``v0`` alone exceeds ``vmax`` it is scaled down and ``v1`` dropped; otherwise ``v1`` is
    shortened so that ``|v0 + s v1| = vmax``.
    """
    sx = v0x + v1x
    sy = v0y + v1y
    if sx * sx + sy * sy <= vmax * vmax:
        return sx, sy
    n0 = math.sqrt(v0x * v0x + v0y * v0y)
    if n0 >= vmax:
        if n0 <= 0.0:
            return 0.0, 0.0
        return v0x / n0 * vmax, v0y / n0 * vmax
    # |v0 + s v1|^2 = vmax^2, solve for s in (0, 1)
    a = v1x * v1x + v1y * v1y
    b = 2.0 * (v0x * v1x + v0y * v1y)
    c = n0 * n0 - vmax * vmax
    s = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    return v0x + s * v1x, v0y + s * v1y


# --- quaternion helpers (Hamilton, (w, x, y, z), body -> NED) -------------------------------------
@njit(error_model="numpy")
def quat_from_euler(phi: float, theta: float, psi: float) -> tuple:
    """Quaternion of the Z-Y-X Euler angles used by the state (R = Rz(psi) Ry(theta) Rx(phi))."""
    cf = math.cos(0.5 * phi)
    sf = math.sin(0.5 * phi)
    ct = math.cos(0.5 * theta)
    st = math.sin(0.5 * theta)
    cp = math.cos(0.5 * psi)
    sp = math.sin(0.5 * psi)
    return (
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    )


@njit(error_model="numpy")
def quat_mul(a: tuple, b: tuple) -> tuple:
    """Hamilton product ``a * b``."""
    return (
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )


@njit(error_model="numpy")
def quat_conj(a: tuple) -> tuple:
    """Inverse of a unit quaternion."""
    return (a[0], -a[1], -a[2], -a[3])


@njit(error_model="numpy")
def quat_canonical(a: tuple) -> tuple:
    """The one of ``a``, ``-a`` with non-negative scalar part (shortest rotation)."""
    if a[0] < 0.0:
        return (-a[0], -a[1], -a[2], -a[3])
    return a


@njit(error_model="numpy")
def quat_normalised(a: tuple) -> tuple:
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3])
    return (a[0] / n, a[1] / n, a[2] / n, a[3] / n)


@njit(error_model="numpy")
def quat_dcm_z(a: tuple) -> tuple:
    """Third column of the rotation matrix of ``a``: the body z axis in NED."""
    w, x, y, z = a
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


@njit(error_model="numpy")
def quat_from_dcm(
    r00: float, r01: float, r02: float,
    r10: float, r11: float, r12: float,
    r20: float, r21: float, r22: float,
) -> tuple:  # fmt: skip
    """Unit quaternion of a rotation matrix (Shepperd's method, as matrix::Quaternion(Dcm))."""
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0)
        w = 0.5 * s
        s = 0.5 / s
        return (w, (r21 - r12) * s, (r02 - r20) * s, (r10 - r01) * s)
    if r00 >= r11 and r00 >= r22:
        s = math.sqrt(1.0 + r00 - r11 - r22)
        x = 0.5 * s
        s = 0.5 / s
        return ((r21 - r12) * s, x, (r01 + r10) * s, (r02 + r20) * s)
    if r11 >= r22:
        s = math.sqrt(1.0 + r11 - r00 - r22)
        y = 0.5 * s
        s = 0.5 / s
        return ((r02 - r20) * s, (r01 + r10) * s, y, (r12 + r21) * s)
    s = math.sqrt(1.0 + r22 - r00 - r11)
    z = 0.5 * s
    s = 0.5 / s
    return ((r10 - r01) * s, (r02 + r20) * s, (r12 + r21) * s, z)


@njit(error_model="numpy")
def quat_between(ux: float, uy: float, uz: float, vx: float, vy: float, vz: float) -> tuple:
    """Shortest rotation taking unit vector ``u`` to unit vector ``v`` (matrix::Quaternion(u,v))."""
    cx = uy * vz - uz * vy
    cy = uz * vx - ux * vz
    cz = ux * vy - uy * vx
    dot = ux * vx + uy * vy + uz * vz
    if math.sqrt(cx * cx + cy * cy + cz * cz) < 1e-5 and dot < 0.0:
        # opposite vectors: rotate by pi about any axis orthogonal to u
        ax, ay, az = abs(ux), abs(uy), abs(uz)
        if ax < ay:
            if ax < az:
                cx, cy, cz = 0.0, uz, -uy
            else:
                cx, cy, cz = uy, -ux, 0.0
        elif ay < az:
            cx, cy, cz = -uz, 0.0, ux
        else:
            cx, cy, cz = uy, -ux, 0.0
        return quat_normalised((0.0, cx, cy, cz))
    return quat_normalised((dot + 1.0, cx, cy, cz))


@njit(error_model="numpy")
def attitude_from_thrust_dir(bzx: float, bzy: float, bzz: float, yaw: float) -> tuple:
    """PX4 bodyzToAttitude: quaternion with body z axis ``bz`` (unit, NED) and heading ``yaw``."""
    # y_C: the desired yaw direction rotated by +90 deg in the horizontal plane
    ycx = -math.sin(yaw)
    ycy = math.cos(yaw)
    # body x = y_C x body_z
    bxx = ycy * bzz
    bxy = -ycx * bzz
    bxz = ycx * bzy - ycy * bzx
    if bzz < 0.0:  # keep the nose forward when inverted
        bxx, bxy, bxz = -bxx, -bxy, -bxz
    if abs(bzz) < 1e-6:
        bxx, bxy, bxz = 0.0, 0.0, 1.0
    n = math.sqrt(bxx * bxx + bxy * bxy + bxz * bxz)
    bxx /= n
    bxy /= n
    bxz /= n
    # body y = body_z x body_x
    byx = bzy * bxz - bzz * bxy
    byy = bzz * bxx - bzx * bxz
    byz = bzx * bxy - bzy * bxx
    return quat_from_dcm(bxx, byx, bzx, bxy, byy, bzy, bxz, byz, bzz)


# --- position and velocity control ----------------------------------------------------------------
@njit(error_model="numpy", inline="always")
def vertical_velocity_setpoint(x, ef: int, esp, cp) -> float:
    """Down-velocity setpoint (m/s): altitude P plus feed-forward, climb/descent limited.

    Only meaningful when ``ef`` has EF_POS_Z or EF_VEL_Z.
    """
    vsz = esp[E_VZ] if ef & EF_VEL_Z else 0.0
    if ef & EF_POS_Z:
        vsz += cp[CP_MPC_Z_P] * (esp[E_PZ] - x[Z])
    return _clamp(vsz, -esp[E_VUP_MAX], esp[E_VDN_MAX])


@njit(error_model="numpy", inline="always")
def thrust_vector(
    x, ef: int, esp, cp, ap, ctl, dt_s: float, freeze_xy: bool
) -> tuple:  # fmt: skip
    """Position P + velocity PID + acceleration-to-thrust of one vehicle, updating integrators.

    ``x`` (12,) state, ``ef``/``esp`` the effective setpoint (``EF_*`` bits, ``E_*`` slots), ``cp``
    packed ControlParams, ``ap`` packed Airframe, ``ctl`` (N_CASCADE+,) memory, ``dt_s`` control
    period (s). ``freeze_xy`` stops the horizontal integrator (on the ground).
    Returns the wanted body z axis (unit, NED) and collective thrust (N): ``(bzx, bzy, bzz, T)``.
    """
    mass = ap[PK_MASS]
    g = ap[PK_G]
    t_full = 4.0 * ap[PK_B] * ap[PK_WMAX] * ap[PK_WMAX]
    vn = x[VN]
    ve = x[VE]
    vd = x[VD]

    # position P -> velocity setpoint (PX4 _positionControl)
    has_vxy = (ef & (EF_POS_XY | EF_VEL_XY)) != 0
    has_vz = (ef & (EF_POS_Z | EF_VEL_Z)) != 0
    vsx = 0.0
    vsy = 0.0
    vsz = 0.0
    fx = esp[E_VX] if ef & EF_VEL_XY else 0.0
    fy = esp[E_VY] if ef & EF_VEL_XY else 0.0
    if ef & EF_POS_XY:
        kxy = cp[CP_MPC_XY_P]
        pvx = kxy * (esp[E_PX] - x[X])
        pvy = kxy * (esp[E_PY] - x[Y])
        # braking limit: never ask for more speed than stops in the remaining distance at
        # MPC_ACC_HOR / 2; the P law's deceleration demand then stays <= MPC_ACC_HOR
        pv = math.sqrt(pvx * pvx + pvy * pvy)
        if kxy > 0.0 and pv > 0.0:
            v_brake = math.sqrt(cp[CP_MPC_ACC_HOR] * pv / kxy)
            if pv > v_brake:
                pvx *= v_brake / pv
                pvy *= v_brake / pv
        vsx, vsy = constrain_xy(pvx, pvy, fx, fy, esp[E_VXY_MAX])
    elif has_vxy:
        vsx, vsy = constrain_xy(0.0, 0.0, fx, fy, esp[E_VXY_MAX])
    if has_vz:
        vsz = vertical_velocity_setpoint(x, ef, esp, cp)

    # velocity PID -> acceleration setpoint (PX4 _velocityControl); D acts on the measurement
    if ctl[C_HAVE_PREV] > 0.0:
        adx = (vn - ctl[C_VPREV_X]) / dt_s
        ady = (ve - ctl[C_VPREV_Y]) / dt_s
        adz = (vd - ctl[C_VPREV_Z]) / dt_s
    else:
        adx = 0.0
        ady = 0.0
        adz = 0.0
    ax = esp[E_AX] if ef & EF_ACC else 0.0
    ay = esp[E_AY] if ef & EF_ACC else 0.0
    az = esp[E_AZ] if ef & EF_ACC else 0.0
    evx = 0.0
    evy = 0.0
    evz = 0.0
    if has_vxy:
        evx = vsx - vn
        evy = vsy - ve
        pxy = cp[CP_MPC_XY_VEL_P_ACC]
        dxy = cp[CP_MPC_XY_VEL_D_ACC]
        ax += pxy * evx + ctl[C_VINT_X] - dxy * adx
        ay += pxy * evy + ctl[C_VINT_Y] - dxy * ady
    if has_vz:
        evz = vsz - vd
        az += cp[CP_MPC_Z_VEL_P_ACC] * evz + ctl[C_VINT_Z] - cp[CP_MPC_Z_VEL_D_ACC] * adz

    # acceleration limits
    ah_req = math.sqrt(ax * ax + ay * ay)
    ah = min(ah_req, cp[CP_MPC_ACC_HOR])
    az_req = az
    az = _clamp(az, -cp[CP_MPC_ACC_UP_MAX], cp[CP_MPC_ACC_DOWN_MAX])

    # acceleration -> thrust vector (PX4 _accelerationControl + vertical priority)
    t_min = cp[CP_MPC_THR_MIN] * t_full
    t_max = cp[CP_MPC_THR_MAX] * t_full
    fz = mass * (g - az)  # upward thrust component (N), > 0 as MPC_ACC_DOWN_MAX < g
    fh = min(mass * ah, fz * math.tan(cp[CP_MPC_TILTMAX_AIR]))
    sat_lo = az_req > az  # less thrust wanted than given (down-acceleration or thrust limit)
    sat_hi = az_req < az  # more thrust wanted than given
    tn = math.sqrt(fz * fz + fh * fh)
    if tn < t_min:  # keep the direction, raise the magnitude to the minimum thrust
        sat_lo = True
        fz *= t_min / tn
        fh *= t_min / tn
    fh_alloc = min(fh, cp[CP_MPC_THR_XY_MARG] * t_max)
    fz_lim = math.sqrt(max(t_max * t_max - fh_alloc * fh_alloc, 0.0))
    if fz > fz_lim:
        sat_hi = True
        fz = fz_lim
    fh_lim = math.sqrt(max(t_max * t_max - fz * fz, 0.0))
    if fh > fh_lim:
        fh = fh_lim
    if ah_req > 1e-9:
        ux = ax / ah_req
        uy = ay / ah_req
    else:
        ux = 0.0
        uy = 0.0
    thrust = math.sqrt(fz * fz + fh * fh)
    bzx = -fh * ux / thrust
    bzy = -fh * uy / thrust
    bzz = fz / thrust

    # anti-windup: vertical by clamping, horizontal by tracking (PX4, after Rundqwist 1990)
    if (sat_lo and evz >= 0.0) or (sat_hi and evz <= 0.0):
        evz = 0.0
    pxy = cp[CP_MPC_XY_VEL_P_ACC]
    if has_vxy and pxy > 0.0:
        ah_prod = fh / mass
        if ah_req > ah_prod:
            arw = 2.0 / pxy
            evx -= arw * (ax - ux * ah_prod)
            evy -= arw * (ay - uy * ah_prod)
    if has_vxy and not freeze_xy:
        ctl[C_VINT_X] += cp[CP_MPC_XY_VEL_I_ACC] * evx * dt_s
        ctl[C_VINT_Y] += cp[CP_MPC_XY_VEL_I_ACC] * evy * dt_s
    if has_vz:
        ctl[C_VINT_Z] = _clamp(ctl[C_VINT_Z] + cp[CP_MPC_Z_VEL_I_ACC] * evz * dt_s, -g, g)
    ctl[C_VPREV_X] = vn
    ctl[C_VPREV_Y] = ve
    ctl[C_VPREV_Z] = vd
    return bzx, bzy, bzz, thrust


# --- attitude control -----------------------------------------------------------------------------
@njit(error_model="numpy", inline="always")
def rate_setpoint(
    x, bzx: float, bzy: float, bzz: float, yaw_sp: float, use_yawrate: bool, yawrate_ff: float, cp
) -> tuple:  # fmt: skip
    """PX4 AttitudeControl::update: body-rate setpoint (rad/s) from the wanted thrust axis and yaw.

    Roll and pitch follow the thrust direction first; only ``MC_YAW_WEIGHT`` of the yaw error enters
    the full-attitude law. The yaw-rate part from the yaw error is limited to ``MPC_YAWRAUTO_MAX``,
    then the yaw-rate feed-forward (about world down) is added and every axis is limited to
    ``MC_*RATE_MAX``.
    """
    q = quat_from_euler(x[PHI], x[THETA], x[PSI])
    qd = attitude_from_thrust_dir(bzx, bzy, bzz, yaw_sp)
    ezx, ezy, ezz = quat_dcm_z(q)
    qd_red = quat_between(ezx, ezy, ezz, bzx, bzy, bzz)
    if abs(qd_red[1]) > 1.0 - 1e-5 or abs(qd_red[2]) > 1.0 - 1e-5:
        qd_red = qd
    else:
        qd_red = quat_mul(qd_red, q)
    q_mix = quat_canonical(quat_mul(quat_conj(qd_red), qd))
    yaw_w = cp[CP_MC_YAW_WEIGHT]
    m0 = _clamp(q_mix[0], -1.0, 1.0)
    m3 = _clamp(q_mix[3], -1.0, 1.0)
    q_yaw = (math.cos(yaw_w * math.acos(m0)), 0.0, 0.0, math.sin(yaw_w * math.asin(m3)))
    qd = quat_mul(qd_red, q_yaw)
    qe = quat_canonical(quat_mul(quat_conj(q), qd))
    kyaw = cp[CP_MC_YAW_P] / yaw_w if yaw_w > 1e-4 else cp[CP_MC_YAW_P]
    wp = 2.0 * qe[1] * cp[CP_MC_ROLL_P]
    wq = 2.0 * qe[2] * cp[CP_MC_PITCH_P]
    yaw_lim = cp[CP_MPC_YAWRAUTO_MAX]
    wr = _clamp(2.0 * qe[3] * kyaw, -yaw_lim, yaw_lim)
    if use_yawrate:
        # world z axis in body coordinates = third row of R
        w, qx, qy, qz = q
        wp += 2.0 * (qx * qz - w * qy) * yawrate_ff
        wq += 2.0 * (qy * qz + w * qx) * yawrate_ff
        wr += (1.0 - 2.0 * (qx * qx + qy * qy)) * yawrate_ff
    wp = _clamp(wp, -cp[CP_MC_ROLLRATE_MAX], cp[CP_MC_ROLLRATE_MAX])
    wq = _clamp(wq, -cp[CP_MC_PITCHRATE_MAX], cp[CP_MC_PITCHRATE_MAX])
    wr = _clamp(wr, -cp[CP_MC_YAWRATE_MAX], cp[CP_MC_YAWRATE_MAX])
    return wp, wq, wr


# --- rate control and mixing ----------------------------------------------------------------------
@njit(error_model="numpy", inline="always")
def mix(thrust: float, tx: float, ty: float, tz: float, ap) -> tuple:
    """Rotor speeds squared (rad^2/s^2) for thrust (N) and body torques (N m), saturated.

    Inverts ``T = b sum(s)``, ``tau_x = d b (s4 - s2)``, ``tau_y = d b (s1 - s3)``,
    ``tau_z = k (s2 + s4 - s1 - s3)`` with every ``s`` in ``[0, omega_max^2]``:

    1. roll and pitch first: if their differential alone does not fit, both are scaled by the
       same factor; the collective is then shifted (up or down) just enough for them to fit;
    2. yaw gets what is left: its torque is reduced until no rotor leaves the range.

    Returns ``(s1, s2, s3, s4, rp_scale, yaw_scale)``: the factors (in [0, 1]) by which roll/pitch
    and yaw torque were reduced, for the rate integrators' anti-windup.
    """
    b = ap[PK_B]
    smax = ap[PK_WMAX] * ap[PK_WMAX]
    db = ap[PK_ARM] * b
    m = thrust / (4.0 * b)
    hx = tx / (2.0 * db)
    hy = ty / (2.0 * db)
    h = max(abs(hx), abs(hy))
    rp_scale = 1.0
    if 2.0 * h > smax:
        rp_scale = smax / (2.0 * h)
        hx *= rp_scale
        hy *= rp_scale
        h = 0.5 * smax
    m = _clamp(m, h, smax - h)
    s1 = m + hy
    s2 = m - hx
    s3 = m - hy
    s4 = m + hx
    c = tz / (4.0 * ap[PK_K])  # +c on the counter-clockwise pair (2, 4), -c on (1, 3)
    c_want = c
    if c > 0.0:
        c = min(c, max(min(smax - s2, smax - s4, s1, s3), 0.0))
    elif c < 0.0:
        c = max(c, -max(min(s2, s4, smax - s1, smax - s3), 0.0))
    yaw_scale = c / c_want if c_want != 0.0 else 1.0
    s1 = _clamp(s1 - c, 0.0, smax)
    s2 = _clamp(s2 + c, 0.0, smax)
    s3 = _clamp(s3 - c, 0.0, smax)
    s4 = _clamp(s4 + c, 0.0, smax)
    return s1, s2, s3, s4, rp_scale, yaw_scale


@njit(error_model="numpy", inline="always")
def _rate_integrate(
    ctl, slot: int, err: float, gain_i: float, lim: float, demand: float, scale: float,
    dt_s: float,
) -> None:  # fmt: skip
    # PX4 RateControl::updateIntegral: stop in the saturated direction, fade for large errors
    if scale < 1.0 and demand * err > 0.0:
        return
    f = err / _I_FACTOR_RATE
    f = max(0.0, 1.0 - f * f)
    ctl[slot] = _clamp(ctl[slot] + f * gain_i * err * dt_s, -lim, lim)


@njit(error_model="numpy", inline="always")
def rates_to_rotors(
    x, wp: float, wq: float, wr: float, thrust: float, cp, ap, ctl, dt_s: float,
    freeze: bool, s_out,
) -> None:  # fmt: skip
    """Body-rate PID -> torques (with gyroscopic compensation) -> mixer; writes ``s_out`` (4,).

    The PID output is an angular acceleration (rad/s^2) multiplied by the inertia; ``freeze``
    holds the integrators (on the ground).
    """
    jx = ap[PK_JXX]
    jy = ap[PK_JYY]
    jz = ap[PK_JZZ]
    p = x[P]
    q = x[Q]
    r = x[R]
    if ctl[C_HAVE_PREV] > 0.0:
        dp = (p - ctl[C_WPREV_P]) / dt_s
        dq = (q - ctl[C_WPREV_Q]) / dt_s
        dr = (r - ctl[C_WPREV_R]) / dt_s
    else:
        dp = 0.0
        dq = 0.0
        dr = 0.0
    ep = wp - p
    eq = wq - q
    er = wr - r
    alp = cp[CP_MC_ROLLRATE_P] * ep + ctl[C_RINT_P] - cp[CP_MC_ROLLRATE_D] * dp
    alq = cp[CP_MC_PITCHRATE_P] * eq + ctl[C_RINT_Q] - cp[CP_MC_PITCHRATE_D] * dq
    alr = cp[CP_MC_YAWRATE_P] * er + ctl[C_RINT_R] - cp[CP_MC_YAWRATE_D] * dr
    # tau = J alpha + w x (J w): cancels the gyroscopic terms of eqs (10)-(12)
    tx = jx * alp + (jz - jy) * q * r
    ty = jy * alq + (jx - jz) * p * r
    tz = jz * alr + (jy - jx) * p * q
    s1, s2, s3, s4, rp_scale, yaw_scale = mix(thrust, tx, ty, tz, ap)
    s_out[0] = s1
    s_out[1] = s2
    s_out[2] = s3
    s_out[3] = s4
    if not freeze:
        _rate_integrate(
            ctl, C_RINT_P, ep, cp[CP_MC_ROLLRATE_I], cp[CP_MC_RR_INT_LIM], alp, rp_scale, dt_s
        )
        _rate_integrate(
            ctl, C_RINT_Q, eq, cp[CP_MC_PITCHRATE_I], cp[CP_MC_PR_INT_LIM], alq, rp_scale, dt_s
        )
        _rate_integrate(
            ctl, C_RINT_R, er, cp[CP_MC_YAWRATE_I], cp[CP_MC_YR_INT_LIM], alr, yaw_scale, dt_s
        )
    ctl[C_WPREV_P] = p
    ctl[C_WPREV_Q] = q
    ctl[C_WPREV_R] = r


@njit(error_model="numpy")
def control_update(x, ef: int, esp, cp, ap, ctl, dt_s: float, on_ground: bool, s_out) -> float:
    """One full cascade update of one vehicle; writes squared rotor speeds to ``s_out`` (4,).

    Returns the collective thrust commanded (N) before mixing. ``on_ground`` freezes the horizontal
    velocity and the rate integrators (PX4 resets them while landed).
    """
    bzx, bzy, bzz, thrust = thrust_vector(x, ef, esp, cp, ap, ctl, dt_s, on_ground)
    use_yr = (ef & EF_YAWRATE) != 0
    wp, wq, wr = rate_setpoint(x, bzx, bzy, bzz, esp[E_YAW], use_yr, esp[E_YAWRATE], cp)
    rates_to_rotors(x, wp, wq, wr, thrust, cp, ap, ctl, dt_s, on_ground, s_out)
    ctl[C_THRUST] = thrust
    ctl[C_HAVE_PREV] = 1.0
    return thrust

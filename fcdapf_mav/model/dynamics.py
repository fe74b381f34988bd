"""The paper's 12-state nonlinear quadrotor model, eqs (1)-(12), as corrected in docs/model.md.

State layout: ``fcdapf_mav.state`` (NED, z down). Input: rotor speeds omega_1..omega_4 (rad/s) in
the plus form of Corke's model, rotor 1 front (+x body), 2 right (+y), 3 rear (-x), 4 left (-y);
rotors 1 and 3 spin clockwise seen from above, 2 and 4 counter-clockwise.

With ``s = omega^2``, thrust ``T = b (s1+s2+s3+s4)`` along body -z, and the body torques

    tau_x = d b (s4 - s2)                 (roll,  eq. 10 corrected to the plus form)
    tau_y = d b (s1 - s3)                 (pitch, eq. 11 corrected to the plus form)
    tau_z = k (s2 + s4 - s1 - s3)         (yaw,   eq. 12 as printed)

Two implementations of the same equations:

* ``derivatives`` / ``rk4_step`` - plain vectorised NumPy over the fleet ``(N, 12)``; the readable
  reference, used by tests to check the compiled kernels.
* ``deriv_into`` / ``rk4_fleet`` - numba-compiled, fused, no temporaries; ``deriv_into`` is also
  called from the flight controller's fused step kernel.

Parameters come packed from ``Airframe.packed()``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fcdapf_mav.model.airframe import (
    PK_ARM,
    PK_B,
    PK_G,
    PK_JXX,
    PK_JYY,
    PK_JZZ,
    PK_K,
    PK_MASS,
)
from fcdapf_mav.state import PHI, POS, PSI, RATES, THETA, VEL


def body_forces(omega: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, ...]:
    """Thrust (N,) and body torques tau_x, tau_y, tau_z (N,) from rotor speeds ``omega`` (N, 4)."""
    s = omega * omega
    b, k, d = params[PK_B], params[PK_K], params[PK_ARM]
    thrust = b * s.sum(axis=1)
    tau_x = d * b * (s[:, 3] - s[:, 1])
    tau_y = d * b * (s[:, 0] - s[:, 2])
    tau_z = k * (s[:, 1] + s[:, 3] - s[:, 0] - s[:, 2])
    return thrust, tau_x, tau_y, tau_z


def derivatives(x: np.ndarray, omega: np.ndarray, params: np.ndarray) -> np.ndarray:
    """State derivative dx/dt (N, 12) of eqs (1)-(12) for fleet state ``x`` (N, 12).

    ``omega`` (N, 4) rotor speeds in rad/s (not saturated here); ``params`` from
    ``Airframe.packed``.
    """
    x = np.atleast_2d(x)
    omega = np.atleast_2d(omega)
    thrust, tau_x, tau_y, tau_z = body_forces(omega, params)
    phi, theta, psi = x[:, PHI], x[:, THETA], x[:, PSI]
    p, q, r = x[:, RATES].T
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(psi), np.cos(psi)
    jx, jy, jz = params[PK_JXX], params[PK_JYY], params[PK_JZZ]
    a = thrust / params[PK_MASS]

    dx = np.empty_like(x)
    dx[:, POS] = x[:, VEL]  # eqs (1)-(3)
    dx[:, PHI] = p + sf * (st / ct) * q + cf * (st / ct) * r  # eq (4)
    dx[:, THETA] = cf * q - sf * r  # eq (5)
    dx[:, PSI] = (sf / ct) * q + (cf / ct) * r  # eq (6)
    vel = dx[:, VEL]
    vel[:, 0] = -a * (cf * st * cp + sf * sp)  # eq (7)
    vel[:, 1] = -a * (cf * st * sp - sf * cp)  # eq (8)
    vel[:, 2] = params[PK_G] - a * (cf * ct)  # eq (9), c_phi c_theta (printed c_phi c_psi)
    dx[:, VEL] = vel
    rates = dx[:, RATES]
    rates[:, 0] = tau_x / jx - (jz - jy) / jx * q * r  # eq (10)
    rates[:, 1] = tau_y / jy - (jx - jz) / jy * p * r  # eq (11)
    rates[:, 2] = tau_z / jz - (jy - jx) / jz * p * q  # eq (12)
    dx[:, RATES] = rates
    return dx


def rk4_step(x: np.ndarray, omega: np.ndarray, params: np.ndarray, dt_s: float) -> np.ndarray:
    """One classical RK4 step of ``dt_s`` seconds, rotor speeds held (zero-order hold). NumPy."""
    k1 = derivatives(x, omega, params)
    k2 = derivatives(x + 0.5 * dt_s * k1, omega, params)
    k3 = derivatives(x + 0.5 * dt_s * k2, omega, params)
    k4 = derivatives(x + dt_s * k3, omega, params)
    return x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(inline="always")
def deriv_into(x: np.ndarray, s: np.ndarray, params: np.ndarray, out: np.ndarray) -> None:
    """dx/dt of one vehicle into ``out`` (12,); ``s`` (4,) holds the squared rotor speeds."""
    b = params[PK_B]
    d = params[PK_ARM]
    k = params[PK_K]
    jx = params[PK_JXX]
    jy = params[PK_JYY]
    jz = params[PK_JZZ]
    a = b * (s[0] + s[1] + s[2] + s[3]) / params[PK_MASS]
    sf = np.sin(x[3])
    cf = np.cos(x[3])
    st = np.sin(x[4])
    ct = np.cos(x[4])
    sp = np.sin(x[5])
    cp = np.cos(x[5])
    p = x[9]
    q = x[10]
    r = x[11]
    tt = st / ct
    out[0] = x[6]
    out[1] = x[7]
    out[2] = x[8]
    out[3] = p + sf * tt * q + cf * tt * r
    out[4] = cf * q - sf * r
    out[5] = (sf * q + cf * r) / ct
    out[6] = -a * (cf * st * cp + sf * sp)
    out[7] = -a * (cf * st * sp - sf * cp)
    out[8] = params[PK_G] - a * cf * ct
    out[9] = d * b * (s[3] - s[1]) / jx - (jz - jy) / jx * q * r
    out[10] = d * b * (s[0] - s[2]) / jy - (jx - jz) / jy * p * r
    out[11] = k * (s[1] + s[3] - s[0] - s[2]) / jz - (jy - jx) / jz * p * q


@njit
def rk4_into(
    x: np.ndarray, s: np.ndarray, params: np.ndarray, dt_s: float, work: np.ndarray
) -> None:
    """One RK4 step of one vehicle, in place on ``x`` (12,); ``work`` is (5, 12) scratch."""
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    tmp = work[4]
    deriv_into(x, s, params, k1)
    for j in range(12):
        tmp[j] = x[j] + 0.5 * dt_s * k1[j]
    deriv_into(tmp, s, params, k2)
    for j in range(12):
        tmp[j] = x[j] + 0.5 * dt_s * k2[j]
    deriv_into(tmp, s, params, k3)
    for j in range(12):
        tmp[j] = x[j] + dt_s * k3[j]
    deriv_into(tmp, s, params, k4)
    h6 = dt_s / 6.0
    for j in range(12):
        x[j] += h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit
def rk4_fleet(
    x: np.ndarray, omega: np.ndarray, params: np.ndarray, dt_s: float, n_steps: int
) -> None:
    """Advance fleet state ``x`` (N, 12) in place by ``n_steps`` RK4 steps, rotor speeds held."""
    n = x.shape[0]
    work = np.empty((5, 12))
    s = np.empty(4)
    for i in range(n):
        for j in range(4):
            s[j] = omega[i, j] * omega[i, j]
        for _ in range(n_steps):
            rk4_into(x[i], s, params, dt_s, work)


def rotor_power_w(omega: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Aerodynamic shaft power per vehicle (N,) in W: sum over rotors of drag torque x speed.

    Rotor drag torque is ``k omega^2`` (the same ``k`` as in eq. 12), so each rotor absorbs
    ``k |omega|^3``. This is mechanical power; battery drain divides it by an efficiency.
    """
    omega = np.atleast_2d(omega)
    return params[PK_K] * np.sum(np.abs(omega) ** 3, axis=1)


__all__ = [
    "body_forces",
    "deriv_into",
    "derivatives",
    "rk4_fleet",
    "rk4_into",
    "rk4_step",
    "rotor_power_w",
]

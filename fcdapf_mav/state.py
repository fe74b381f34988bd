"""Layout of the 12-state quadrotor vector: the one place that knows it.

Fleet state is a float64 array of shape ``(N, NX)``; row ``i`` is vehicle ``i``. The frame is local
NED: ``x`` north, ``y`` east, ``z`` down (metres), from the paper's state
``[x y z phi theta psi k l m p q r]`` (eqs 1-12):

=====  =========  ======================================  ======
index  name       meaning                                 unit
=====  =========  ======================================  ======
0      X          north position                          m
1      Y          east position                           m
2      Z          down position (altitude is ``-Z``)      m
3      PHI        roll (Z-Y-X Euler)                      rad
4      THETA      pitch                                   rad
5      PSI        yaw (heading from north, clockwise)     rad
6      VN         north velocity (paper's ``k``)          m/s
7      VE         east velocity (paper's ``l``)           m/s
8      VD         down velocity (paper's ``m``)           m/s
9      P          body roll rate                          rad/s
10     Q          body pitch rate                         rad/s
11     R          body yaw rate                           rad/s
=====  =========  ======================================  ======

Use the constants and slices below, never bare indices, anywhere else in the code.
"""

from __future__ import annotations

import numpy as np

X, Y, Z = 0, 1, 2
PHI, THETA, PSI = 3, 4, 5
VN, VE, VD = 6, 7, 8
P, Q, R = 9, 10, 11

NX = 12
"""Length of one vehicle's state vector."""

NU = 4
"""Number of inputs: rotor speeds omega_1..omega_4 (rad/s)."""

POS = slice(X, Z + 1)
ATT = slice(PHI, PSI + 1)
VEL = slice(VN, VD + 1)
RATES = slice(P, R + 1)


def fleet_state(n: int) -> np.ndarray:
    """Return a zeroed fleet state ``(n, NX)``: every vehicle at the origin, level, at rest."""
    if n < 1:
        raise ValueError(f"fleet size must be >= 1, got {n}")
    return np.zeros((n, NX), dtype=np.float64)

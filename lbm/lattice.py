"""D2Q9 lattice constants, in one place.

Velocities c_i, weights w_i, opposite directions and the colour-gradient
perturbation constants B_i (Liu, Valocchi & Kang, PRE 85, 046309 (2012);
Leclaire et al., J. Comput. Phys. 246 (2013)). Lattice units throughout:
dx = dt = 1, sound speed c_s^2 = 1/3.

Ordering: 0 rest, 1-4 axis directions (E, N, W, S), 5-8 diagonals
(NE, NW, SW, SE). "N" is +y, which is *down* in image order (row index y
grows downward); the physics does not care which way y points.
"""

import numpy as np

from .node_model import equilibrium as _equilibrium
from .node_model import kinetic

Q = 9
C = np.array(
    [[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1], [1, 1], [-1, 1], [-1, -1], [1, -1]],
    dtype=np.int32,
)
CX = tuple(int(v) for v in C[:, 0])
CY = tuple(int(v) for v in C[:, 1])
W = (4 / 9, 1 / 9, 1 / 9, 1 / 9, 1 / 9, 1 / 36, 1 / 36, 1 / 36, 1 / 36)
OPPOSITE = (0, 3, 4, 1, 2, 7, 8, 5, 6)
# Perturbation constants: sum_i [w_i (c_i.n)^2 - B_i] = 0, so the
# perturbation adds no mass.
B = (-4 / 27, 2 / 27, 2 / 27, 2 / 27, 2 / 27, 5 / 108, 5 / 108, 5 / 108, 5 / 108)
# 1/|c_i| (0 for the rest direction, whose cos(theta) is defined as 0).
INV_NORM = (0.0, 1.0, 1.0, 1.0, 1.0) + (float(1 / np.sqrt(2)),) * 4
CS2 = 1.0 / 3.0


def equilibrium(rho, ux, uy):
    """Second-order equilibrium f_i^eq(rho, u), numpy, shape (9, ...)."""
    rho, ux, uy = np.broadcast_arrays(np.asarray(rho, float), ux, uy)
    usq = kinetic(ux, uy)
    out = np.empty((Q,) + rho.shape)
    for i in range(Q):
        out[i] = _equilibrium(W[i], rho, CX[i] * ux + CY[i] * uy, usq)
    return out

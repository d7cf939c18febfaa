"""A same-run peer for the solver's speed: a single-phase D2Q9 BGK step in Taichi.

Shared machines drift by 2-3x between hours, so an absolute MLUPS figure
says as much about the neighbours as about the code. This is a
well-laid-out single-phase Taichi D2Q9 BGK kernel (44 MLUPS on the 2-core
development machine when first measured): one population set, float32
structure-of-arrays (9, ny, nx), pull streaming fused with the collision,
periodic in both directions with the interior loop free of wrapping, two
buffers. ``benchmarks.lbm`` times it beside each workload, repeat by repeat,
and reports the ratio.
"""

import time

import taichi as ti

from lbm.kernels import border_node, neighbour
from lbm.lattice import CX, CY, Q, W


@ti.func
def _bgk_node(f: ti.template(), g: ti.template(), omega: float, y, x, ny, nx, periodic: ti.template()):
    v = ti.Vector([0.0] * Q)
    for i in ti.static(range(Q)):
        v[i] = f[i, neighbour(y - CY[i], ny, periodic), neighbour(x - CX[i], nx, periodic)]
    r = 0.0
    jx = 0.0
    jy = 0.0
    for i in ti.static(range(Q)):
        r += v[i]
        jx += CX[i] * v[i]
        jy += CY[i] * v[i]
    ux = jx / r
    uy = jy / r
    usq = 1.5 * (ux * ux + uy * uy)
    for i in ti.static(range(Q)):
        cu = CX[i] * ux + CY[i] * uy
        g[i, y, x] = v[i] + omega * (W[i] * r * (1.0 + 3.0 * cu + 4.5 * cu * cu - usq) - v[i])


@ti.kernel
def _bgk_step(f: ti.template(), g: ti.template(), omega: float):
    ny, nx = f.shape[1], f.shape[2]
    for y, x in ti.ndrange((1, ny - 1), (1, nx - 1)):
        _bgk_node(f, g, omega, y, x, ny, nx, False)
    for k in range(2 * nx + 2 * (ny - 2)):
        y, x = border_node(k, ny, nx)
        _bgk_node(f, g, omega, y, x, ny, nx, True)


@ti.kernel
def _rest(f: ti.template()):
    for y, x in ti.ndrange(f.shape[1], f.shape[2]):
        for i in ti.static(range(Q)):
            f[i, y, x] = W[i] * (1.0 + 0.01 * ti.sin(0.05 * x))


class BGKPeer:
    """Single-phase D2Q9 BGK on a (ny, nx) periodic box; :meth:`mlups` times n steps."""

    def __init__(self, shape, real=ti.f32):
        ny, nx = shape
        self.shape = shape
        self.f = [ti.field(real, shape=(Q, ny, nx)) for _ in range(2)]
        _rest(self.f[0])
        self.step(10)  # compile and warm up
        ti.sync()

    def step(self, n: int) -> None:
        for k in range(n):
            _bgk_step(self.f[k % 2], self.f[1 - k % 2], 1.0)

    def mlups(self, n: int) -> float:
        t = time.perf_counter()
        self.step(n)
        ti.sync()
        return self.shape[0] * self.shape[1] * n / (time.perf_counter() - t) / 1e6

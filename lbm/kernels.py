"""Taichi kernels of one colour-gradient time step (the hot loops).

One step is three fused passes over the lattice, pull scheme, two swapped
population buffers:

1. :func:`moments`   stream (pull) f^R, f^B and store phi and rho;
2. :func:`collide_stream`  pull again, then near-contact force, BGK + Guo
   forcing + perturbation + recolouring, writing the post-collision
   populations to the other buffer; inlet and outlet nodes get their
   equilibrium populations here too;
3. :func:`bounce_back`  fill the wall nodes' bounced-back populations.

Model (Liu, Valocchi & Kang, PRE 85 046309 (2012); Leclaire et al. 2013;
near-contact force after Montessori et al., PRF 4 072202 (2019)):

* phi = (rho_R - rho_B)/(rho_R + rho_B); grad phi = 3 sum_i w_i c_i phi(x+c_i)
* 1/nu = (1+phi)/(2 nu_R) + (1-phi)/(2 nu_B), tau = 3 nu + 1/2
* f_i* = f_i - omega (f_i - f_i^eq) + S_i(Guo) + (A/2)|g| [w_i (c_i.g)^2/|g|^2 - B_i]
* f^R_i = (rho_R/rho) f_i* + beta (rho_R rho_B/rho^2) cos(theta_i) w_i rho,
  f^B_i = f_i* - f^R_i

Walls are half-way bounce-back. To keep the pull loop free of wall tests,
:func:`bounce_back` writes into each solid node, for every direction j a
fluid node pulls from it, the value that bounces back: f_j(s) = f*_opp(j)(s + c_j).
"""
import taichi as ti

from .lattice import CX, CY, INV_NORM, B, Q, W

FLUID, SOLID, INLET, OUTLET = 0, 1, 2, 3
# direction pairs (i, opposite(i)) with c_opp = -c_i
PAIRS = ((1, 3), (2, 4), (5, 7), (6, 8))


@ti.func
def _wrap(i, n):
    # periodic wrap for |offset| <= n, cheaper than an integer modulo
    j = i
    if j < 0:
        j += n
    elif j >= n:
        j -= n
    return j


@ti.func
def _nb(i, n, periodic: ti.template()):
    # neighbour index; interior nodes (periodic=False) never leave the domain
    j = i
    if ti.static(periodic):
        j = _wrap(i, n)
    return j


@ti.func
def _border_node(k, ny, nx):
    """(y, x) of the k-th node on the domain's edge rows and columns."""
    y = 0
    x = 0
    if k < nx:
        x = k
    elif k < 2 * nx:
        y = ny - 1
        x = k - nx
    else:
        j = k - 2 * nx
        y = 1 + j % (ny - 2)
        if j >= ny - 2:
            x = nx - 1
    return y, x


@ti.func
def _pull2(fR: ti.template(), fB: ti.template(), i: ti.template(), y, x, ny, nx, periodic: ti.template()):
    # Both colours of direction i from the upstream node. No wall test here:
    # solid nodes hold the bounced-back values (see bounce_back).
    ys = y
    xs = x
    if ti.static(CY[i] != 0):
        ys = _nb(y - CY[i], ny, periodic)
    if ti.static(CX[i] != 0):
        xs = _nb(x - CX[i], nx, periodic)
    return fR[i, ys, xs], fB[i, ys, xs]


@ti.func
def _grad_phi(phi: ti.template(), y, x, ny, nx, periodic: ti.template()):
    gx = 0.0
    gy = 0.0
    for i in ti.static(range(1, Q)):
        yn = _nb(y + CY[i], ny, periodic)
        xn = _nb(x + CX[i], nx, periodic)
        p = phi[yn, xn]  # solid nodes hold wall_phi (set in moments)
        gx += 3.0 * W[i] * CX[i] * p
        gy += 3.0 * W[i] * CY[i] * p
    return gx, gy


@ti.func
def _moments_node(fR: ti.template(), fB: ti.template(), flag: ti.template(), phi: ti.template(),
                  rho: ti.template(), wall_phi, y, x, ny, nx, periodic: ti.template()):
    if flag[y, x] == SOLID:
        phi[y, x] = wall_phi
        rho[y, x] = 1.0
    else:
        r = 0.0
        b = 0.0
        for i in ti.static(range(Q)):
            a, c = _pull2(fR, fB, i, y, x, ny, nx, periodic)
            r += a
            b += c
        rho[y, x] = r + b
        phi[y, x] = (r - b) / (r + b)


@ti.func
def moments(fR: ti.template(), fB: ti.template(), flag: ti.template(),
            phi: ti.template(), rho: ti.template(), wall_phi: float):
    """Stream (pull) both colours and store phi and rho at every node.

    Interior nodes run without periodic wrapping, the edge nodes in a second loop.
    """
    ny, nx = phi.shape
    for y, x in ti.ndrange((1, ny - 1), (1, nx - 1)):
        _moments_node(fR, fB, flag, phi, rho, wall_phi, y, x, ny, nx, False)
    for k in range(2 * nx + 2 * (ny - 2)):
        y, x = _border_node(k, ny, nx)
        _moments_node(fR, fB, flag, phi, rho, wall_phi, y, x, ny, nx, True)


@ti.func
def _in_near_contact(phi: ti.template(), flag: ti.template(), y, x, ny, nx, p0, nxu, nyu, h_min: int):
    """1 if the interface at node (y, x) faces another droplet's interface closer than h_min.

    Local search along the normal (documented in the README): from an
    interface node x (|phi| < 0.9) with unit normal n = grad phi/|grad phi|
    (pointing into its own droplet), march outward to x - k n for
    k = 1..h_min (nearest node). If phi first drops at least 0.1 below
    phi(x) and then climbs back above phi(x), the ray has crossed a film of
    continuous phase into another droplet, with the same-phi isolines k lu
    apart: the film is thinner than h_min. The march stops at walls.
    """
    pmin = p0
    hit = 0
    for k in range(1, h_min + 1):
        if hit == 0:
            xs = _wrap(ti.cast(ti.round(x - k * nxu), ti.i32), nx)
            ys = _wrap(ti.cast(ti.round(y - k * nyu), ti.i32), ny)
            if flag[ys, xs] == SOLID:
                hit = -1
            else:
                p = phi[ys, xs]
                pmin = ti.min(pmin, p)
                if pmin < p0 - 0.1 and p > p0:
                    hit = 1
    return hit == 1


@ti.func
def _collide_node(fR: ti.template(), fB: ti.template(), gR: ti.template(), gB: ti.template(),
                  flag: ti.template(), phi: ti.template(), rho: ti.template(),
                  ux_f: ti.template(), uy_f: ti.template(), ext_x: ti.template(), ext_y: ti.template(),
                  in_ux: ti.template(), in_uy: ti.template(), in_phi: ti.template(),
                  repulsion: ti.template(), force_field: ti.template(),
                  omega0: float, a_nu: float, b_nu: float, A: float, beta: float,
                  bfx: float, bfy: float, outlet_rho: float, A_h: float, h_min: int,
                  y, x, ny, nx, periodic: ti.template()):
    kind = flag[y, x]
    if kind == FLUID:
        f = ti.Vector([0.0] * Q)
        r_red = 0.0
        for i in ti.static(range(Q)):
            a, b = _pull2(fR, fB, i, y, x, ny, nx, periodic)
            r_red += a
            f[i] = a + b
        r = rho[y, x]
        p = phi[y, x]
        gx, gy = _grad_phi(phi, y, x, ny, nx, periodic)
        g2 = gx * gx + gy * gy
        inv_g = 0.0
        if g2 > 1e-12:
            inv_g = 1.0 / ti.sqrt(g2)
        Fx = bfx
        Fy = bfy
        if ti.static(force_field):
            Fx += ext_x[y, x]
            Fy += ext_y[y, x]
        if ti.static(repulsion):
            # near-contact repulsion F = -A_h n_out delta_I, delta_I = |grad phi|:
            # pushes the interface back into its own droplet (Montessori et al.)
            if g2 > 1e-6 and ti.abs(p) < 0.9:
                if _in_near_contact(phi, flag, y, x, ny, nx, p, gx * inv_g, gy * inv_g, h_min):
                    Fx += A_h * gx
                    Fy += A_h * gy
        jx = 0.0
        jy = 0.0
        for i in ti.static(range(Q)):
            if ti.static(CX[i] != 0):
                jx += CX[i] * f[i]
            if ti.static(CY[i] != 0):
                jy += CY[i] * f[i]
        inv_r = 1.0 / r
        ux = (jx + 0.5 * Fx) * inv_r
        uy = (jy + 0.5 * Fy) * inv_r
        ux_f[y, x] = ux
        uy_f[y, x] = uy
        # harmonic viscosity interpolation: 1/nu = a + b phi
        omega = omega0
        if b_nu != 0.0:
            omega = 1.0 / (3.0 / (a_nu + b_nu * p) + 0.5)
        usq = 1.5 * (ux * ux + uy * uy)
        # BGK toward f^eq, pairwise: opposite directions share the even
        # part of f^eq and flip the odd one. The rest population takes
        # the remainder so that sum_i f_i^eq = rho holds to rounding (the
        # float32 weights do not sum to exactly 1, which otherwise makes
        # the mass creep up ~1e-8 per step).
        sum_eq = 0.0
        for k in ti.static(range(4)):
            i, o = ti.static(PAIRS[k])
            cu = CX[i] * ux + CY[i] * uy
            wr = W[i] * r
            even = wr * (1.0 + 4.5 * cu * cu - usq)
            odd = 3.0 * wr * cu
            sum_eq += 2.0 * even
            f[i] += omega * (even + odd - f[i])
            f[o] += omega * (even - odd - f[o])
        f[0] += omega * (r - sum_eq - f[0])
        if Fx != 0.0 or Fy != 0.0:
            # Guo forcing S_i = (1 - omega/2) w_i [3 (c_i - u).F + 9 (c_i.u)(c_i.F)]
            guo = 1.0 - 0.5 * omega
            uF3 = 3.0 * (ux * Fx + uy * Fy)
            sum_s = 0.0
            for k in ti.static(range(4)):
                i, o = ti.static(PAIRS[k])
                cu = CX[i] * ux + CY[i] * uy
                cF = CX[i] * Fx + CY[i] * Fy
                gw = guo * W[i]
                even = gw * (9.0 * cu * cF - uF3)
                odd = 3.0 * gw * cF
                sum_s += 2.0 * even
                f[i] += even + odd
                f[o] += even - odd
            f[0] -= sum_s
        # colour fraction rho_R/rho from the red mass itself: 0.5 (1 + phi)
        # cancels catastrophically where phi ~ -1
        cR = r_red * inv_r
        if g2 > 1e-12:
            # perturbation (A/2)|g| [w_i (c_i.g)^2/|g|^2 - B_i] and
            # recolouring beta (rho_R rho_B/rho^2) cos(theta_i) w_i rho
            g = g2 * inv_g
            half_A = 0.5 * A
            seg = beta * 0.25 * r * (1.0 - p * p) * inv_g
            sum_pert = 0.0
            for k in ti.static(range(4)):
                i, o = ti.static(PAIRS[k])
                cg = CX[i] * gx + CY[i] * gy
                pert = half_A * (W[i] * cg * cg * inv_g - B[i] * g)
                sum_pert += 2.0 * pert
                rec = seg * W[i] * INV_NORM[i] * cg
                fi = f[i] + pert
                fo = f[o] + pert
                fri = cR * fi + rec
                fro = cR * fo - rec
                gR[i, y, x] = fri
                gB[i, y, x] = fi - fri
                gR[o, y, x] = fro
                gB[o, y, x] = fo - fro
            f0 = f[0] - sum_pert  # sum_i [w_i (c_i.n)^2 - B_i] = 0
            fr0 = cR * f0
            gR[0, y, x] = fr0
            gB[0, y, x] = f0 - fr0
        else:
            for i in ti.static(range(Q)):
                fr = cR * f[i]
                gR[i, y, x] = fr
                gB[i, y, x] = f[i] - fr
    elif kind == INLET or kind == OUTLET:
        # velocity inlet (first column): imposed u and phi, density of the
        # downstream neighbour, so the inflow keeps its flux against any
        # pressure the flow builds up (the inlet node's own moments mix in
        # populations wrapped from the outlet)
        r = rho[y, x + 1]
        ux = in_ux[y, x]
        uy = in_uy[y, x]
        p = in_phi[y, x]
        if kind == OUTLET:
            # pressure outlet: imposed density, velocity and colour of the
            # upstream neighbour (outlets sit on the edge column, collided after
            # the interior, so this is the current step's velocity)
            r = outlet_rho
            ux = ux_f[y, x - 1]
            uy = uy_f[y, x - 1]
            p = phi[y, x - 1]
        ux_f[y, x] = ux
        uy_f[y, x] = uy
        usq = 1.5 * (ux * ux + uy * uy)
        cR = 0.5 * (1.0 + p)
        for i in ti.static(range(Q)):
            cu = CX[i] * ux + CY[i] * uy
            feq = W[i] * r * (1.0 + 3.0 * cu + 4.5 * cu * cu - usq)
            gR[i, y, x] = cR * feq
            gB[i, y, x] = feq - cR * feq


@ti.func
def collide_stream(fR: ti.template(), fB: ti.template(), gR: ti.template(), gB: ti.template(),
                   flag: ti.template(), phi: ti.template(), rho: ti.template(),
                   ux_f: ti.template(), uy_f: ti.template(), ext_x: ti.template(), ext_y: ti.template(),
                   in_ux: ti.template(), in_uy: ti.template(), in_phi: ti.template(),
                   repulsion: ti.template(), force_field: ti.template(),
                   omega0: float, a_nu: float, b_nu: float, A: float, beta: float,
                   bfx: float, bfy: float, outlet_rho: float, A_h: float, h_min: int):
    """Pull f^R, f^B from (fR, fB), collide, recolour, write (gR, gB) (interior, then edges)."""
    ny, nx = phi.shape
    for y, x in ti.ndrange((1, ny - 1), (1, nx - 1)):
        _collide_node(fR, fB, gR, gB, flag, phi, rho, ux_f, uy_f, ext_x, ext_y, in_ux, in_uy, in_phi,
                      repulsion, force_field, omega0, a_nu, b_nu, A, beta, bfx, bfy, outlet_rho, A_h,
                      h_min, y, x, ny, nx, False)
    for k in range(2 * nx + 2 * (ny - 2)):
        y, x = _border_node(k, ny, nx)
        _collide_node(fR, fB, gR, gB, flag, phi, rho, ux_f, uy_f, ext_x, ext_y, in_ux, in_uy, in_phi,
                      repulsion, force_field, omega0, a_nu, b_nu, A, beta, bfx, bfy, outlet_rho, A_h,
                      h_min, y, x, ny, nx, True)


@ti.func
def bounce_back(fR: ti.template(), fB: ti.template(), links: ti.template(), n_links: int):
    """Half-way bounce-back: links[k] = (ys, xs, j, yf, xf), solid s, fluid f = s + c_j."""
    for k in range(n_links):
        ys = links[k, 0]
        xs = links[k, 1]
        j = links[k, 2]
        yf = links[k, 3]
        xf = links[k, 4]
        jo = links[k, 5]
        fR[j, ys, xs] = fR[jo, yf, xf]
        fB[j, ys, xs] = fB[jo, yf, xf]


@ti.kernel
def step(fR: ti.template(), fB: ti.template(), gR: ti.template(), gB: ti.template(),
         flag: ti.template(), phi: ti.template(), rho: ti.template(),
         ux: ti.template(), uy: ti.template(), ext_x: ti.template(), ext_y: ti.template(),
         in_ux: ti.template(), in_uy: ti.template(), in_phi: ti.template(), links: ti.template(),
         n_links: int, repulsion: ti.template(), force_field: ti.template(),
         omega0: float, a_nu: float, b_nu: float, A: float, beta: float, bfx: float, bfy: float,
         wall_phi: float, outlet_rho: float, A_h: float, h_min: int):
    """One full time step, (fR, fB) -> (gR, gB), as one launch of three parallel loops."""
    moments(fR, fB, flag, phi, rho, wall_phi)
    collide_stream(fR, fB, gR, gB, flag, phi, rho, ux, uy, ext_x, ext_y, in_ux, in_uy, in_phi,
                   repulsion, force_field, omega0, a_nu, b_nu, A, beta, bfx, bfy, outlet_rho, A_h, h_min)
    bounce_back(gR, gB, links, n_links)


@ti.kernel
def update_moments(fR: ti.template(), fB: ti.template(), flag: ti.template(), phi: ti.template(),
                   rho: ti.template(), wall_phi: float):
    """phi and rho of the current populations (for read-out)."""
    moments(fR, fB, flag, phi, rho, wall_phi)


@ti.kernel
def apply_bounce_back(fR: ti.template(), fB: ti.template(), links: ti.template(), n_links: int):
    bounce_back(fR, fB, links, n_links)


@ti.kernel
def initialise(fR: ti.template(), fB: ti.template(), phi0: ti.types.ndarray(), ux0: ti.types.ndarray(),
               uy0: ti.types.ndarray(), rho0: ti.types.ndarray()):
    """f^R = (1+phi)/2 f^eq(rho, u), f^B = (1-phi)/2 f^eq(rho, u)."""
    for y, x in ti.ndrange(phi0.shape[0], phi0.shape[1]):
        ux = ux0[y, x]
        uy = uy0[y, x]
        r = rho0[y, x]
        usq = 1.5 * (ux * ux + uy * uy)
        cR = 0.5 * (1.0 + phi0[y, x])
        for i in ti.static(range(Q)):
            cu = CX[i] * ux + CY[i] * uy
            feq = W[i] * r * (1.0 + 3.0 * cu + 4.5 * cu * cu - usq)
            fR[i, y, x] = cR * feq
            fB[i, y, x] = feq - cR * feq

"""The lattice's fields and the Taichi kernels of one colour-gradient time step (the hot loops).

:class:`Lattice` holds every field once (two population buffers per
colour, phi, rho, u, forces, inlet values, wall links) and the step's
parameters (lbm.node_model.STEP_PARAMETERS) in one struct; its kernels
read them from ``self``. One step is three fused passes over
the lattice, pull scheme, two swapped population buffers:

1. moments: stream (pull) f^R, f^B and store phi and rho (inlet nodes
   read the imposed phi, outlet nodes their own populations: nothing is
   wrapped from the opposite edge);
2. collision: pull again, then the body force (uniform, per node, near-
   contact repulsion), BGK + Guo forcing + perturbation + recolouring,
   writing the post-collision populations to the other buffer; outlet
   nodes get their equilibrium populations here too;
3. bounce-back: fill the wall nodes' bounced-back populations, and the
   inlet nodes' (bounce-back with the momentum of the imposed velocity).

What a node computes is lbm.node_model's formulas, named after the terms
of the model, which the C kernel runs too (translated by
lbm.node_codegen); all are inlined by Taichi into one loop body.

Model (Liu, Valocchi & Kang, PRE 85 046309 (2012); Leclaire et al. 2013;
near-contact force after Montessori et al., PRF 4 072202 (2019)):

* phi = (rho_R - rho_B)/(rho_R + rho_B); grad phi = 3 sum_i w_i c_i phi(x+c_i)
* 1/nu = (1+phi)/(2 nu_R) + (1-phi)/(2 nu_B), tau = 3 nu + 1/2
* f_i* = f_i - omega (f_i - f_i^eq) + S_i(Guo) + (A'/2)|g| [w_i (c_i.g)^2/|g|^2 - B_i],
  A' = A tau_interface / tau(phi) (sigma = (2/9) A tau_interface at any viscosity ratio)
* f^R_i = (rho_R/rho) f_i* + beta (rho_R rho_B/rho^2) cos(theta_i) w_i rho,
  f^B_i = f_i* - f^R_i

Walls are half-way bounce-back. To keep the pull loop free of wall tests,
the bounce-back pass writes into each solid node, for every direction j a
fluid node pulls from it, the value that bounces back: f_j(s) = f*_opp(j)(s + c_j).

Velocity inlets are half-way bounce-back with the momentum of the imposed
velocity u_in (Ladd; Krüger et al. 2017, section 5.3.3), in each colour:
f^k_j(s) = f^k*_opp(j)(s + c_j) + c^k_in k_j rho0 (c_j . u_in), with
c^R_in = (1 + phi_in)/2, rho0 = 1 and k_j = 6 w_j / sum of 6 w over the
links the inlet node has into fluid (1 away from walls). The bounced part
carries no net mass or colour across the inlet face, so each inlet node
delivers exactly rho0 u_in of mass per step, (1 + phi_in)/2 of it
dispersed, whatever the pressure in front of it (a density taken from the
fluid would let the pressure raise the inflow, by up to 3 % in a channel).
"""

import numpy as np
import taichi as ti

from . import node_model
from .lattice import CX, CY, INV_NORM, B, Q, W
from .node_model import STEP_PARAMETERS

FLUID, SOLID, INLET, OUTLET = 0, 1, 2, 3
# direction pairs (i, opposite(i)) with c_opp = -c_i
PAIRS = ((1, 3), (2, 4), (5, 7), (6, 8))
#: float32 lattices sum each colour's mass in int32 counts of 2^-MASS_BITS (Lattice.to_mass): a node's nine
#: populations (each |f| < 4, their sum below 4) fit in 2^31 counts, and a count is 1.9e-9 of a population
MASS_BITS = 29
MASS_SCALE = float(2**MASS_BITS)
#: the integer ones among the step's parameters (node_model.STEP_PARAMETERS; the rest are REAL)
INTEGER_STEP_PARAMETERS = frozenset(k for k, v in STEP_PARAMETERS.items() if v.integer)
#: lbm.node_model's formulas as Taichi functions: what a node computes, written once for both kernels
node = node_model.taichi_functions(ti)


# ----------------------------------------------------------------------- index helpers (shared with
# benchmarks.bgk_peer, so both loop over the lattice the same way)
@ti.func
def wrap(i, n):
    """Periodic wrap for |offset| <= n, cheaper than an integer modulo."""
    j = i
    if j < 0:
        j += n
    elif j >= n:
        j -= n
    return j


@ti.func
def neighbour(i, n, periodic: ti.template()):
    """Neighbour index; interior nodes (periodic=False) never leave the domain."""
    j = i
    if ti.static(periodic):
        j = wrap(i, n)
    return j


@ti.func
def border_node(k, ny, nx):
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


@ti.data_oriented
class Lattice:
    """The fields of one (ny, nx) D2Q9 two-colour lattice and the kernels that step them.

    Attributes (Taichi fields, lattice units, image order (y, x))
    ----------
    fR, fB : two (Q, ny, nx) buffers each, the populations of the dispersed (R) and continuous (B) fluid
    flag : (ny, nx) int8, FLUID, SOLID, INLET or OUTLET
    phi, rho, ux, uy : (ny, nx), the moments (u is written by the collision)
    force_x, force_y : (ny, nx), the per-node body force (used when ``force_field`` is on)
    inlet_ux, inlet_uy, inlet_phi : (ny, nx), what the inlet nodes impose
    links : (n_links, 6) int32 wall links (ys, xs, j, yf, xf, opp(j)), see ``solver.wall_links``
    inlet_links : (n_inlet_links, 8) int32 inlet links (ys, xs, j, yf, xf, opp(j), cx_j, cy_j),
        see ``solver.inlet_links`` (None: no inlet)
    inlet_share : (n_inlet_links,) k_j of each inlet link (see above)
    params : 0-d struct field of ``STEP_PARAMETERS``
    repulsion : bool, whether the near-contact search is compiled in (A_h > 0)
    """

    def __init__(
        self,
        shape,
        real,
        flags: np.ndarray,
        links: np.ndarray,
        repulsion: bool,
        inlet_links: np.ndarray | None = None,
        inlet_share: np.ndarray | None = None,
    ):
        ny, nx = shape
        self.shape, self.real, self.repulsion = (ny, nx), real, bool(repulsion)
        self.fR = [ti.field(real, shape=(Q, ny, nx)) for _ in range(2)]
        self.fB = [ti.field(real, shape=(Q, ny, nx)) for _ in range(2)]
        self.flag = ti.field(ti.i8, shape=(ny, nx))
        self.flag.from_numpy(flags)
        (
            self.phi,
            self.rho,
            self.ux,
            self.uy,
            self.force_x,
            self.force_y,
            self.inlet_ux,
            self.inlet_uy,
            self.inlet_phi,
        ) = (ti.field(real, shape=(ny, nx)) for _ in range(9))
        self.n_links = len(links)
        self.links = ti.field(ti.i32, shape=(max(1, len(links)), 6))  # n_links = 0: the loop is skipped
        if len(links):
            self.links.from_numpy(links)
        self.n_inlet_links = 0 if inlet_links is None else len(inlet_links)
        self.inlet_links = ti.field(ti.i32, shape=(max(1, self.n_inlet_links), 8))
        self.inlet_share = ti.field(real, shape=max(1, self.n_inlet_links))
        if self.n_inlet_links:
            self.inlet_links.from_numpy(inlet_links.astype(np.int32))
            self.inlet_share.from_numpy(np.asarray(inlet_share, dtype=np.float32 if real == ti.f32 else np.float64))
        members = {k: (ti.i32 if k in INTEGER_STEP_PARAMETERS else real) for k in STEP_PARAMETERS}
        self.params = ti.types.struct(**members).field(shape=())

    def set_parameters(self, **values) -> None:
        """Set every entry of ``STEP_PARAMETERS`` (floats; h_min an int)."""
        if set(values) != set(STEP_PARAMETERS):
            raise KeyError(f"step parameters: expected {sorted(STEP_PARAMETERS)}, got {sorted(values)}")
        for k, v in values.items():
            setattr(self.params[None], k, v)

    # ------------------------------------------------------------------------------ streaming, moments
    @ti.func
    def pull(self, src: ti.template(), i: ti.template(), y, x, periodic: ti.template()):
        """Both colours of direction i from the upstream node.

        No wall test here: solid nodes hold the bounced-back values (see ``bounce_back``).
        """
        ny, nx = ti.static(self.shape)
        ys = y
        xs = x
        if ti.static(CY[i] != 0):
            ys = neighbour(y - CY[i], ny, periodic)
        if ti.static(CX[i] != 0):
            xs = neighbour(x - CX[i], nx, periodic)
        return self.fR[src][i, ys, xs], self.fB[src][i, ys, xs]

    @ti.func
    def colour_gradient(self, y, x, periodic: ti.template()):
        """grad phi = 3 sum_i w_i c_i phi(x + c_i) (solid nodes hold wall_phi, set by the moments)."""
        ny, nx = ti.static(self.shape)
        gx = 0.0
        gy = 0.0
        for i in ti.static(range(1, Q)):
            p = self.phi[neighbour(y + CY[i], ny, periodic), neighbour(x + CX[i], nx, periodic)]
            gx += 3.0 * W[i] * CX[i] * p
            gy += 3.0 * W[i] * CY[i] * p
        return gx, gy

    @ti.func
    def moments_node(self, src: ti.template(), y, x, periodic: ti.template()):
        kind = self.flag[y, x]
        if kind == SOLID:
            self.phi[y, x] = self.params[None].wall_phi
            self.rho[y, x] = 1.0
        elif kind == INLET:  # rho is read out only: see ``update_moments``
            self.phi[y, x] = self.inlet_phi[y, x]
        elif kind == OUTLET:  # its own equilibrium populations (pulling would wrap from the inlet)
            r = 0.0
            b = 0.0
            for i in ti.static(range(Q)):
                r += self.fR[src][i, y, x]
                b += self.fB[src][i, y, x]
            self.rho[y, x] = r + b
            self.phi[y, x] = (r - b) / (r + b)
        else:
            r = 0.0
            b = 0.0
            for i in ti.static(range(Q)):
                a, c = self.pull(src, i, y, x, periodic)
                r += a
                b += c
            self.rho[y, x] = r + b
            self.phi[y, x] = (r - b) / (r + b)

    @ti.func
    def velocity_node(self, src: ti.template(), y, x, periodic: ti.template(), force_field: ti.template()):
        """u = (sum_i c_i f_i + F/2) / rho of the pulled populations (fluid), the imposed u (inlets)."""
        kind = self.flag[y, x]
        if kind == FLUID:
            jx = 0.0
            jy = 0.0
            for i in ti.static(range(Q)):
                a, b = self.pull(src, i, y, x, periodic)
                if ti.static(CX[i] != 0):
                    jx += CX[i] * (a + b)
                if ti.static(CY[i] != 0):
                    jy += CY[i] * (a + b)
            gx, gy = self.colour_gradient(y, x, periodic)
            g2 = gx * gx + gy * gy
            Fx, Fy = self.body_force(y, x, self.phi[y, x], gx, gy, g2, node.inverse_norm(g2), force_field)
            ux, uy = node.velocity(jx, jy, Fx, Fy, 1.0 / self.rho[y, x])
            self.ux[y, x] = ux
            self.uy[y, x] = uy
        elif kind == INLET:
            self.ux[y, x] = self.inlet_ux[y, x]
            self.uy[y, x] = self.inlet_uy[y, x]

    # ------------------------------------------------------------------------------------------ forces
    @ti.func
    def in_near_contact(self, y, x, p0, nxu, nyu):
        """1 if the interface at node (y, x) faces another droplet's interface closer than h_min.

        Local search along the normal (documented in docs/solver.md): from an
        interface node x (|phi| < 0.9) with unit normal n = grad phi/|grad phi|
        (pointing into its own droplet), march outward to x - k n for
        k = 1..h_min (nearest node). If phi first drops at least 0.1 below
        phi(x) and then climbs back above phi(x), the ray has crossed a film of
        continuous phase into another droplet, with the same-phi isolines k lu
        apart: the film is thinner than h_min. The march stops at walls.
        """
        ny, nx = ti.static(self.shape)
        pmin = p0
        hit = 0
        if not (ti.abs(nxu) <= 1.0 and ti.abs(nyu) <= 1.0):
            hit = -1  # a non-finite normal (the run has blown up): no march, no index out of the lattice
        for k in range(1, self.params[None].h_min + 1):
            if hit == 0:
                xs = wrap(ti.cast(ti.round(x - k * nxu), ti.i32), nx)
                ys = wrap(ti.cast(ti.round(y - k * nyu), ti.i32), ny)
                if self.flag[ys, xs] == SOLID:
                    hit = -1
                else:
                    p = self.phi[ys, xs]
                    pmin = ti.min(pmin, p)
                    if pmin < p0 - 0.1 and p > p0:
                        hit = 1
        return hit == 1

    @ti.func
    def body_force(self, y, x, p, gx, gy, g2, inv_g, force_field: ti.template()):
        """node_model.body_force at node (y, x): the repulsion where the near-contact search hits."""
        prm = self.params[None]
        field_x = 0.0
        field_y = 0.0
        if ti.static(force_field):
            field_x = self.force_x[y, x]
            field_y = self.force_y[y, x]
        repel = 0.0
        if ti.static(self.repulsion):
            if g2 > 1e-6 and ti.abs(p) < 0.9:
                if self.in_near_contact(y, x, p, gx * inv_g, gy * inv_g):
                    repel = prm.A_h
        return node.body_force(prm, field_x, field_y, repel, gx, gy, force_field, self.repulsion)

    @ti.func
    def rest_populations(self, dst: ti.template(), y, x, mass_R, mass_B, sum_R, sum_B):
        """Each colour's rest population is what its moving ones leave of the colour's mass.

        The collision and the recolouring conserve each colour exactly in real
        arithmetic (sum_i [w_i (c_i.n)^2 - B_i] = 0, the recolouring terms
        cancel in pairs, sum_i S_i = 0); taking f^k_0 as the remainder keeps
        their float32 rounding (the colour fraction, the pair sums) from
        drifting the masses, node by node and step by step. The node's mass
        and the moving populations are summed exactly (``to_mass``) and the
        remainder rounded once: in float32 sums the same rounding repeats
        every step of a steady flow and adds up (1.1e-6 of a droplet's mass
        in 10^4 steps, against 2e-7; BENCHMARKS.md).
        """
        self.fR[dst][0, y, x] = self.from_mass(mass_R - sum_R)
        self.fB[dst][0, y, x] = self.from_mass(mass_B - sum_B)

    @ti.func
    def to_mass(self, v):
        """A population in the units of the colour-mass sums, which add without rounding.

        float64 lattices: float64 (a float32 or float64 population is exact
        in it, sums of nine nearly so). float32 lattices: an int32 count of
        2^-MASS_BITS, truncated, so integer sums (associative, exact, and
        cheaper than float64 in vectors: 1.05-1.15x the native step, BENCHMARKS.md).
        Truncation loses no mass: a moving population written at step t is
        pulled at t + 1 as the same float and truncated alike, so its
        truncation cancels in the lattice's sum; the rest population is a
        count rounded to float32, a whole count again. The error left is
        the rest population's rounding, as in float64.
        """
        if ti.static(self.real == ti.f32):
            return ti.cast(v * MASS_SCALE, ti.i32)
        else:
            return ti.cast(v, ti.f64)

    @ti.func
    def from_mass(self, m):
        """A colour-mass sum (``to_mass``) as a population, rounded once."""
        if ti.static(self.real == ti.f32):
            return ti.cast(m, ti.f32) * (1.0 / MASS_SCALE)
        else:
            return ti.cast(m, self.real)

    @ti.func
    def no_mass(self):
        """Zero in the units of the colour-mass sums."""
        if ti.static(self.real == ti.f32):
            return 0
        else:
            return ti.f64(0.0)

    @ti.func
    def fluid_node(
        self, src: ti.template(), dst: ti.template(), y, x, periodic: ti.template(), force_field: ti.template()
    ):
        """Pull, then collide (node_model: BGK + Guo + perturbation + recolouring, pair by pair), write ``dst``."""
        prm = self.params[None]
        f = ti.Vector([0.0] * Q)
        mass_R = self.no_mass()
        mass_B = self.no_mass()
        for i in ti.static(range(Q)):
            a, b = self.pull(src, i, y, x, periodic)
            mass_R += self.to_mass(a)
            mass_B += self.to_mass(b)
            f[i] = a + b
        r = self.rho[y, x]
        p = self.phi[y, x]
        gx, gy = self.colour_gradient(y, x, periodic)
        g2 = gx * gx + gy * gy
        inv_g = node.inverse_norm(g2)
        Fx, Fy = self.body_force(y, x, p, gx, gy, g2, inv_g, force_field)
        jx = 0.0
        jy = 0.0
        for i in ti.static(range(Q)):
            if ti.static(CX[i] != 0):
                jx += CX[i] * f[i]
            if ti.static(CY[i] != 0):
                jy += CY[i] * f[i]
        inv_r = 1.0 / r
        ux, uy = node.velocity(jx, jy, Fx, Fy, inv_r)
        self.ux[y, x] = ux
        self.uy[y, x] = uy
        viscosity_ratio = prm.b_nu != 0.0
        omega = node.relaxation_rate(prm, p, viscosity_ratio)
        usq, guo, uF3, g, half_A, seg = node.node_factors(prm, r, p, ux, uy, Fx, Fy, g2, inv_g, omega, viscosity_ratio)
        # colour fraction rho_R/rho from the red mass itself: 0.5 (1 + phi) cancels catastrophically where phi ~ -1
        cR = self.from_mass(mass_R) * inv_r
        # no gradient and no force: the terms that vanish there are left out (the same populations)
        bulk = g2 <= 1e-12 and Fx == 0.0 and Fy == 0.0
        sum_R = self.no_mass()
        sum_B = self.no_mass()
        for k in ti.static(range(4)):
            i, o = ti.static(PAIRS[k])
            fri, fbi, fro, fbo = node.pair_update(
                prm,
                CX[i],
                CY[i],
                W[i],
                B[i],
                INV_NORM[i],
                f[i],
                f[o],
                r,
                ux,
                uy,
                omega,
                Fx,
                Fy,
                gx,
                gy,
                inv_g,
                cR,
                usq,
                guo,
                uF3,
                g,
                half_A,
                seg,
                bulk,
            )
            self.fR[dst][i, y, x] = fri
            self.fB[dst][i, y, x] = fbi
            self.fR[dst][o, y, x] = fro
            self.fB[dst][o, y, x] = fbo
            sum_R += self.to_mass(fri) + self.to_mass(fro)
            sum_B += self.to_mass(fbi) + self.to_mass(fbo)
        self.rest_populations(dst, y, x, mass_R, mass_B, sum_R, sum_B)

    @ti.func
    def outlet_node(self, dst: ti.template(), y, x):
        """Pressure outlet (last column): equilibrium populations at the imposed density with the
        velocity and colour of the upstream neighbour (outlets sit on the edge column, collided
        after the interior, so this is the current step's velocity)."""
        r = self.params[None].outlet_rho
        ux = self.ux[y, x - 1]
        uy = self.uy[y, x - 1]
        cR = 0.5 * (1.0 + self.phi[y, x - 1])
        self.ux[y, x] = ux
        self.uy[y, x] = uy
        usq = node.kinetic(ux, uy)
        for i in ti.static(range(Q)):
            feq = node.equilibrium(W[i], r, CX[i] * ux + CY[i] * uy, usq)
            self.fR[dst][i, y, x] = cR * feq
            self.fB[dst][i, y, x] = feq - cR * feq

    @ti.func
    def collide_node(
        self, src: ti.template(), dst: ti.template(), y, x, periodic: ti.template(), force_field: ti.template()
    ):
        kind = self.flag[y, x]
        if kind == FLUID:
            self.fluid_node(src, dst, y, x, periodic, force_field)
        elif kind == OUTLET:
            self.outlet_node(dst, y, x)

    # ------------------------------------------------------------------------------------------ passes
    @ti.func
    def moments(self, src: ti.template()):
        """Stream (pull) both colours and store phi and rho; interior without wrapping, then the edges."""
        ny, nx = ti.static(self.shape)
        for y, x in ti.ndrange((1, ny - 1), (1, nx - 1)):
            self.moments_node(src, y, x, False)
        for k in range(2 * nx + 2 * (ny - 2)):
            y, x = border_node(k, ny, nx)
            self.moments_node(src, y, x, True)

    @ti.func
    def collide_stream(self, src: ti.template(), dst: ti.template(), force_field: ti.template()):
        """Pull from ``src``, collide, recolour, write ``dst`` (interior, then edges)."""
        ny, nx = ti.static(self.shape)
        for y, x in ti.ndrange((1, ny - 1), (1, nx - 1)):
            self.collide_node(src, dst, y, x, False, force_field)
        for k in range(2 * nx + 2 * (ny - 2)):
            y, x = border_node(k, ny, nx)
            self.collide_node(src, dst, y, x, True, force_field)

    @ti.func
    def link(self, table: ti.template(), k):
        """Row k of a link table: (ys, xs, j, yf, xf, opp(j)), boundary node s, fluid f = s + c_j."""
        return table[k, 0], table[k, 1], table[k, 2], table[k, 3], table[k, 4], table[k, 5]

    @ti.func
    def bounce_back(self, buf: ti.template()):
        """Half-way bounce-back at the walls: solid s gets f_j(s) = f*_opp(j)(s + c_j)."""
        for k in range(self.n_links):
            ys, xs, j, yf, xf, jo = self.link(self.links, k)
            self.fR[buf][j, ys, xs] = self.fR[buf][jo, yf, xf]
            self.fB[buf][j, ys, xs] = self.fB[buf][jo, yf, xf]

    @ti.func
    def inlet_bounce_back(self, buf: ti.template()):
        """Velocity inlets: bounce-back plus the imposed momentum k_j rho0 (c_j . u_in), split by colour."""
        for k in range(self.n_inlet_links):
            ys, xs, j, yf, xf, jo = self.link(self.inlet_links, k)
            cu = self.inlet_links[k, 6] * self.inlet_ux[ys, xs] + self.inlet_links[k, 7] * self.inlet_uy[ys, xs]
            mR, mB = node.inlet_momentum(self.inlet_share[k], cu, self.inlet_phi[ys, xs])
            self.fR[buf][j, ys, xs] = self.fR[buf][jo, yf, xf] + mR
            self.fB[buf][j, ys, xs] = self.fB[buf][jo, yf, xf] + mB

    # ----------------------------------------------------------------------------------------- kernels
    @ti.kernel
    def step(self, src: ti.template(), force_field: ti.template()):
        """One full time step, buffer ``src`` -> buffer ``1 - src``, as one launch of three parallel loops."""
        self.moments(src)
        self.collide_stream(src, ti.static(1 - src), force_field)
        self.bounce_back(ti.static(1 - src))
        self.inlet_bounce_back(ti.static(1 - src))

    @ti.kernel
    def update_moments(self, src: ti.template(), force_field: ti.template()):
        """phi, rho and u of the populations in buffer ``src`` (for read-out): the state at one time.

        The step writes u in its collision, from the populations it collides;
        after the step the stored populations are one step further on, so u is
        recomputed here from them (with the half force of the Guo scheme), as
        phi and rho are. The step itself never reads a u from before its own
        collision, so this changes no population.
        """
        self.moments(src)
        ny, nx = ti.static(self.shape)
        for y, x in ti.ndrange((1, ny - 1), (1, nx - 1)):
            self.velocity_node(src, y, x, False, force_field)
        for k in range(2 * nx + 2 * (ny - 2)):
            y, x = border_node(k, ny, nx)
            self.velocity_node(src, y, x, True, force_field)
        for y, x in ti.ndrange(ny, nx):  # outlets copy their upstream neighbour's u, computed above,
            if self.flag[y, x] == OUTLET:  # inlets show their right neighbour's density (the step needs none)
                self.ux[y, x] = self.ux[y, x - 1]
                self.uy[y, x] = self.uy[y, x - 1]
            elif self.flag[y, x] == INLET:
                self.rho[y, x] = self.rho[y, x + 1]

    @ti.kernel
    def apply_bounce_back(self, buf: ti.template()):
        self.bounce_back(buf)

    @ti.kernel
    def apply_inlet_bounce_back(self, buf: ti.template()):
        """The inlets' populations for the first step from an initial state (a restored one holds its own)."""
        self.inlet_bounce_back(buf)

    @ti.kernel
    def initialise(
        self, phi0: ti.types.ndarray(), ux0: ti.types.ndarray(), uy0: ti.types.ndarray(), rho0: ti.types.ndarray()
    ):
        """Buffer 0: f^R = (1+phi)/2 f^eq(rho, u), f^B = (1-phi)/2 f^eq(rho, u)."""
        for y, x in ti.ndrange(phi0.shape[0], phi0.shape[1]):
            ux = ux0[y, x]
            uy = uy0[y, x]
            r = rho0[y, x]
            usq = node.kinetic(ux, uy)
            cR = 0.5 * (1.0 + phi0[y, x])
            for i in ti.static(range(Q)):
                feq = node.equilibrium(W[i], r, CX[i] * ux + CY[i] * uy, usq)
                self.fR[0][i, y, x] = cR * feq
                self.fB[0][i, y, x] = feq - cR * feq

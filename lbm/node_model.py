"""The node update's arithmetic, written once: the step's parameters and the formulas both kernels run.

The model's terms (lbm.kernels' docstring states the model) are the small
functions below, in a subset of Python that three targets read:

* the Taichi kernels (lbm.kernels) call them as ``ti.func``s
  (:func:`taichi_functions`);
* the C kernel (lbm/native_step.c) calls the same functions translated to C
  (lbm.node_codegen, at build time: nothing generated is checked in);
* numpy calls them as they are (the initial populations).

The loops around them (which nodes, which populations are pulled, the
rings of rows, the vector runs of the C kernel) stay hand-written in each
kernel; what a node computes from what it pulled is here only.

The subset: scalar arithmetic (+ - * /, ``sqrt``), comparisons, ``and`` /
``or`` / ``not``, ``x if c else y``, ``if`` / ``else``, assignments and
augmented assignments, calls of the functions above the caller, and one
``return`` at the end (a value, or a tuple of names). ``prm`` is the
step's parameters (:data:`STEP_PARAMETERS`: attributes in Python and
Taichi, the ``Lattice`` struct's members in C); the arguments named in
:data:`SWITCHES` are compile-time switches in C (ints the compiler folds),
every other value is REAL (the lattice's float32 or float64).

A new scalar parameter of the step is its entry in :data:`STEP_PARAMETERS`
(how it follows from lbm.parameters.FluidParameters) and its use through
``prm`` in a formula here; docs/solver.md walks through one.
"""

from __future__ import annotations

import dataclasses
import math
import types
from collections.abc import Callable

from numpy import sqrt  # noqa: F401  (the formulas' sqrt in Python; ti.sqrt in Taichi, SQRT in C)


@dataclasses.dataclass(frozen=True)
class StepParameter:
    """One scalar parameter of the step: what it is, and its value from a FluidParameters."""

    meaning: str
    value: Callable
    integer: bool = False


#: The scalar parameters of a step (lattice units); the C struct holds the REAL ones first, then the integers.
STEP_PARAMETERS = {
    "omega0": StepParameter(
        "1/tau of the continuous phase (all nodes when the viscosities are equal)", lambda p: 1.0 / p.tau_continuous
    ),
    "a_nu": StepParameter(
        "harmonic viscosity interpolation 1/nu = a_nu + b_nu phi",
        lambda p: 0.5 * (1.0 / p.nu_dispersed + 1.0 / p.nu_continuous),
    ),
    "b_nu": StepParameter(
        "(0 for equal viscosities: omega = omega0 everywhere)",
        lambda p: 0.5 * (1.0 / p.nu_dispersed - 1.0 / p.nu_continuous),
    ),
    "A": StepParameter("perturbation strength (surface tension)", lambda p: p.A),
    "tau_interface": StepParameter(
        "tau at phi = 0: the perturbation is scaled by tau_interface/tau(phi)", lambda p: p.tau_interface
    ),
    "beta": StepParameter("recolouring (interface sharpness) in (0, 1]", lambda p: p.beta),
    "bfx": StepParameter("uniform body force density, x", lambda p: p.body_force[0]),
    "bfy": StepParameter("uniform body force density, y", lambda p: p.body_force[1]),
    "wall_phi": StepParameter("phi the walls present to the colour gradient", lambda p: p.wall_phi),
    "outlet_rho": StepParameter("density imposed at pressure outlets", lambda p: p.outlet_rho),
    "A_h": StepParameter("near-contact repulsion strength (0: off)", lambda p: p.A_h),
    "h_min": StepParameter("near-contact range, nodes", lambda p: int(math.floor(p.h_min)), integer=True),
}

#: arguments that are compile-time switches (ints in C), not values
SWITCHES = frozenset({"viscosity_ratio", "force_field", "repulsion", "bulk"})


def step_parameter_values(params) -> dict:
    """{name: value} of every STEP_PARAMETERS entry for a FluidParameters."""
    return {name: entry.value(params) for name, entry in STEP_PARAMETERS.items()}


# ------------------------------------------------------------------------------------------ the formulas
def inverse_norm(g2):
    """1/|g| from |g|^2, 0 where there is no gradient (|g|^2 <= 1e-12: no interface)."""
    return 1.0 / sqrt(g2) if g2 > 1e-12 else 0.0


def relaxation_rate(prm, p, viscosity_ratio):
    """omega = 1/tau at phase field p: 1/nu = a_nu + b_nu phi (harmonic viscosity interpolation), tau = 3 nu + 1/2."""
    return 1.0 / (3.0 / (prm.a_nu + prm.b_nu * p) + 0.5) if viscosity_ratio else prm.omega0


def body_force(prm, field_x, field_y, repel, gx, gy, force_field, repulsion):
    """The force density on a node: uniform + the per-node field + the near-contact repulsion repel grad phi
    (repel = A_h where the search found a film thinner than h_min, else 0), which pushes an interface in
    near contact back into its own droplet (Montessori et al.)."""
    Fx = prm.bfx
    Fy = prm.bfy
    if force_field:
        Fx += field_x
        Fy += field_y
    if repulsion:
        Fx += repel * gx
        Fy += repel * gy
    return Fx, Fy


def velocity(jx, jy, Fx, Fy, inv_r):
    """u = (sum_i c_i f_i + F/2) / rho (Guo's half force), from the momentum j and 1/rho."""
    ux = (jx + 0.5 * Fx) * inv_r
    uy = (jy + 0.5 * Fy) * inv_r
    return ux, uy


def kinetic(ux, uy):
    """1.5 |u|^2, the equilibrium's velocity term."""
    return 1.5 * (ux * ux + uy * uy)


def equilibrium(w, r, cu, usq):
    """f_i^eq = w_i rho (1 + 3 c_i.u + 4.5 (c_i.u)^2 - 1.5 u^2) of one direction (cu = c_i.u, usq = kinetic)."""
    return w * r * (1.0 + 3.0 * cu + 4.5 * cu * cu - usq)


def node_factors(prm, r, p, ux, uy, Fx, Fy, g2, inv_g, omega, viscosity_ratio):
    """What every direction pair of a node's collision shares: (usq, Guo's 1 - omega/2 and 3 u.F, |g|, the
    perturbation's A'/2 and the recolouring's beta rho_R rho_B / (rho |g|)).

    A' = A tau_interface / tau(phi): the perturbation makes a capillary stress proportional to A' tau(phi)
    (Liu et al. 2012: sigma = (2/9) A tau), so holding A' tau at A tau_interface gives sigma = (2/9) A
    tau_interface at any viscosity ratio. rho_R rho_B / rho^2 = (1 - phi^2) / 4.
    """
    usq = kinetic(ux, uy)
    guo = 1.0 - 0.5 * omega
    uF3 = 3.0 * (ux * Fx + uy * Fy)
    g = g2 * inv_g
    half_A = 0.5 * prm.A * (prm.tau_interface * omega if viscosity_ratio else 1.0)
    seg = prm.beta * 0.25 * r * (1.0 - p * p) * inv_g
    return usq, guo, uF3, g, half_A, seg


# fmt: off
def pair_update(prm, cx, cy, w, b, inv_norm, fi, fo, r, ux, uy, omega, Fx, Fy, gx, gy, inv_g, cR,
                usq, guo, uF3, g, half_A, seg, bulk):
    # fmt: on
    """The collision of one direction pair (i, opposite(i)) of a node, both colours: (f^R_i, f^B_i, f^R_o, f^B_o).

    ``fi``, ``fo``: the pulled populations f_i = f^R_i + f^B_i; (cx, cy), w, b, inv_norm: direction i's c_i,
    w_i, B_i and 1/|c_i|; cR = rho_R / rho; the rest from :func:`node_factors`. Opposite directions share
    the even parts of each term and flip the odd ones:

    * BGK toward f^eq(rho, u);
    * Guo's forcing S_i = (1 - omega/2) w_i [3 (c_i - u).F + 9 (c_i.u)(c_i.F)];
    * the perturbation (A'/2)|g| [w_i (c_i.g)^2/|g|^2 - B_i];
    * the recolouring f^R_i = cR f_i* + beta (rho_R rho_B/rho^2) cos(theta_i) w_i rho, f^B_i = f_i* - f^R_i.

    ``bulk``: a node with no colour gradient and no force, where the last three vanish (each colour takes
    its share cR). prm is unused here today: a new parameter of the collision is read from it.
    """
    cu = cx * ux + cy * uy
    wr = w * r
    even = wr * (1.0 + 4.5 * cu * cu - usq)
    odd = 3.0 * wr * cu
    fi = fi + omega * (even + odd - fi)
    fo = fo + omega * (even - odd - fo)
    rec = 0.0
    if not bulk:
        cF = cx * Fx + cy * Fy
        gw = guo * w
        even_s = gw * (9.0 * cu * cF - uF3)
        odd_s = 3.0 * gw * cF
        fi += even_s + odd_s
        fo += even_s - odd_s
        cg = cx * gx + cy * gy
        pert = half_A * (w * cg * cg * inv_g - b * g)
        rec = seg * w * inv_norm * cg
        fi += pert
        fo += pert
    fri = cR * fi + rec
    fro = cR * fo - rec
    fbi = fi - fri
    fbo = fo - fro
    return fri, fbi, fro, fbo


def inlet_momentum(share, cu, phi_in):
    """What a velocity inlet's link adds to each colour's bounced population: k_j rho0 (c_j . u_in), rho0 = 1,
    split by the inlet's colour (1 + phi_in) / 2 (Ladd; Krüger et al. 2017, 5.3.3)."""
    m = share * cu
    mR = 0.5 * (1.0 + phi_in) * m
    mB = m - mR
    return mR, mB


#: the formulas, callee before caller (the order C needs them in)
FORMULAS = (
    inverse_norm,
    relaxation_rate,
    body_force,
    velocity,
    kinetic,
    equilibrium,
    node_factors,
    pair_update,
    inlet_momentum,
)


def taichi_functions(ti) -> types.SimpleNamespace:
    """The formulas as Taichi functions (``ti.func``), calling each other and ``ti.sqrt``."""
    scope = dict(globals(), sqrt=ti.sqrt)
    out = {}
    for f in FORMULAS:
        out[f.__name__] = ti.func(types.FunctionType(f.__code__, scope, f.__name__, f.__defaults__))
    scope.update(out)
    return types.SimpleNamespace(**out)

"""Physical and numerical parameters of the colour-gradient model, validated.

All quantities are in lattice units (lu for length, ts for time steps,
mass per node for density). "R" (red) is the dispersed phase, phi = +1;
"B" (blue) is the continuous phase, phi = -1.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers

from .errors import ParameterError  # noqa: F401  (re-exported)


@dataclasses.dataclass(frozen=True)
class FluidParameters:
    """Parameters of the two-phase D2Q9 colour-gradient solver.

    Attributes
    ----------
    tau_dispersed, tau_continuous : float
        BGK relaxation times (ts) of the two fluids; kinematic viscosity
        nu = (tau - 1/2)/3 (lu^2/ts). Must be > 1/2.
    A : float
        Perturbation amplitude; sets the surface tension
        (see :attr:`surface_tension`). >= 0.
    beta : float
        Recolouring (segregation) parameter in (0, 1]; larger is a thinner
        interface.
    body_force : (float, float)
        Uniform body force density (fx, fy) in lattice units (mass lu/ts^2
        per node), applied with Guo's scheme. y points down (image rows).
    A_h : float
        Strength of the near-contact repulsion (force per node, lattice
        units). 0 switches it off; must be >= 0.
    h_min : float
        Film thickness (lu) below which the repulsion acts.
    wall_phi : float
        Phase-field value the walls present to the colour gradient: -1
        (default) makes walls wetted by the continuous phase, so droplets
        keep a film of continuous phase between them and the wall; 0 is
        neutral wetting (contact angle 90 degrees).
    outlet_rho : float
        Density imposed at pressure-outlet nodes (mass/node).
    max_velocity : float
        Stability guard: a run stops when any |u| exceeds it (lu/ts).
    check_every : int
        Steps between stability checks.
    """

    tau_dispersed: float = 1.0
    tau_continuous: float = 1.0
    A: float = 0.01
    beta: float = 0.7
    body_force: tuple[float, float] = (0.0, 0.0)
    A_h: float = 0.0
    h_min: float = 3.0
    wall_phi: float = -1.0
    outlet_rho: float = 1.0
    max_velocity: float = 0.3
    check_every: int = 100

    def __post_init__(self):
        for field in dataclasses.fields(self):  # numbers, and finite, before any range: inf passes ``>`` tests
            value = getattr(self, field.name)
            if field.name == "body_force":
                continue
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ParameterError(f"{field.name} = {value!r} must be a number")
            if not math.isfinite(value):
                raise ParameterError(f"{field.name} = {value} must be a finite number")
        if not (self.outlet_rho > 0.0):
            raise ParameterError(f"outlet_rho = {self.outlet_rho} must be > 0 (a density, mass/node)")
        for name in ("tau_dispersed", "tau_continuous"):
            tau = getattr(self, name)
            if not (tau > 0.5):
                raise ParameterError(f"{name} = {tau} must be > 0.5 (viscosity (tau - 1/2)/3 would be <= 0)")
        if not (0.0 < self.beta <= 1.0):
            raise ParameterError(f"beta = {self.beta} must lie in (0, 1]")
        if not (self.A >= 0.0):
            raise ParameterError(f"A = {self.A} must be >= 0 (negative surface tension)")
        if not (self.A_h >= 0.0):
            raise ParameterError(f"A_h = {self.A_h} must be >= 0 (a negative value attracts interfaces)")
        if not (self.h_min >= 1.0):
            raise ParameterError(f"h_min = {self.h_min} must be >= 1 lattice unit")
        if not (-1.0 <= self.wall_phi <= 1.0):
            raise ParameterError(f"wall_phi = {self.wall_phi} must lie in [-1, 1]")
        if len(self.body_force) != 2 or not all(math.isfinite(v) for v in self.body_force):
            raise ParameterError(f"body_force = {self.body_force} must be two finite numbers")
        if not (0.0 < self.max_velocity <= 0.5):
            raise ParameterError(f"max_velocity = {self.max_velocity} must lie in (0, 0.5]")
        if int(self.check_every) < 1:
            raise ParameterError(f"check_every = {self.check_every} must be >= 1")
        object.__setattr__(self, "body_force", tuple(float(v) for v in self.body_force))

    @property
    def nu_dispersed(self) -> float:
        """Kinematic viscosity of the dispersed phase (lu^2/ts)."""
        return (self.tau_dispersed - 0.5) / 3.0

    @property
    def nu_continuous(self) -> float:
        """Kinematic viscosity of the continuous phase (lu^2/ts)."""
        return (self.tau_continuous - 0.5) / 3.0

    @property
    def tau_interface(self) -> float:
        """Relaxation time at phi = 0 (harmonic mean of the viscosities)."""
        nu = 2.0 / (1.0 / self.nu_dispersed + 1.0 / self.nu_continuous)
        return 3.0 * nu + 0.5

    @property
    def surface_tension(self) -> float:
        """Surface tension sigma (lattice units, mass/ts^2).

        sigma = (2/9) A tau (Liu, Valocchi & Kang 2012) with tau = tau_interface,
        at any viscosity ratio: the solver scales the perturbation by
        tau_interface/tau(phi), so that A tau is the same across the interface.
        This is the flat interface's tension. Measured by Laplace's law over
        tau_dispersed, tau_continuous 0.7-1.3, beta 0.3-0.99, A 0.005-0.04
        (``python -m benchmarks.laplace``, lbm.laplace, radii 10-30): within
        4 % everywhere, whether fitted through the origin or with the curvature
        term of a diffuse interface, dp = sigma / R (1 + delta / R), delta 0.2
        to 0.9 lu (larger at small beta): the pressure jump of a droplet of
        radius R is that much above sigma / R (at R = 10 and beta <= 0.5 up to
        5.5 %). A straight line with a free intercept folds that term into
        its slope (up to +8 %); a closed box has no such offset.
        """
        return (2.0 / 9.0) * self.A * self.tau_interface

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self))

    @classmethod
    def from_json(cls, text: str) -> FluidParameters:
        d = json.loads(text)
        d["body_force"] = tuple(d["body_force"])
        return cls(**d)


def validate_inlet_velocity(ux, uy) -> None:
    """Raise ParameterError if an inlet speed exceeds 0.1 lu/ts (Mach limit)."""
    import numpy as np

    speed = np.hypot(np.asarray(ux, float), np.asarray(uy, float))
    if speed.size and not np.all(np.isfinite(speed)):
        raise ParameterError("inlet velocity contains NaN or inf")
    # the float32 copy of a speed of exactly 0.1 reads 0.1000000015: the limit allows for that rounding
    if speed.size and speed.max() > 0.1 * (1 + 1e-6):
        raise ParameterError(
            f"inlet speed {speed.max():.3g} lu/ts exceeds 0.1 (compressibility errors grow as u^2/c_s^2)"
        )

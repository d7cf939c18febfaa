"""Laplace's law measured by the solver: static droplets, their pressure jumps, and the fits of sigma.

A droplet of radius R at rest in a periodic box holds a pressure jump
dp = rho_in / 3 - rho_out / 3 (the ideal-gas equation of state of D2Q9,
c_s^2 = 1/3). For a sharp interface dp = sigma / R; a diffuse one a few
nodes wide adds a curvature correction, dp = sigma / R (1 + delta / R),
with delta of the order of the interface width (a Tolman length; the phase
field's mass gives R, the radius of the equimolar surface, while the
tension acts a little inside it). :func:`pressure_jump` measures dp after
the droplet has relaxed, averaged over the box's acoustic oscillations;
:func:`laplace_fits` fits the jumps of several radii three ways:

- ``origin``: dp = sigma / R, least squares through the origin;
- ``intercept``: dp = sigma / R + c, the straight line with a free offset
  (a closed box has no offset: c only absorbs the 1/R^2 term);
- ``tolman``: dp = sigma (1 / R + delta / R^2), sigma and delta free.

Lattice units throughout (lu, ts, mass/ts^2 for sigma).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .parameters import FluidParameters
from .phase_field import tanh_disks

#: steps before the jump is read, then the samples it is averaged over, SAMPLE_EVERY steps apart
RELAX_STEPS = 3000
SAMPLES = 40
SAMPLE_EVERY = 25
#: the jump is read this far inside and outside the interface (lu), clear of its diffuse width
INSIDE, OUTSIDE = 4.0, 6.0


def pressure_jump(params: FluidParameters, radius: float, steps: int = RELAX_STEPS, samples: int = SAMPLES):
    """(equimolar radius lu, pressure jump mass/ts^2) of a static droplet, averaged over ``samples`` reads."""
    from .solver import ColorGradientSolver

    n = int(2 * radius + 40)
    s = ColorGradientSolver((n, n), params)
    s.set_state(tanh_disks((n, n), [(n / 2, n / 2)], [radius], width=2.0))
    s.step(steps)
    y, x = np.mgrid[0:n, 0:n]
    r = np.hypot(x - n / 2, y - n / 2)
    reads = []
    for _ in range(samples):
        s.step(SAMPLE_EVERY)
        phi, rho = s.phi, s.rho
        r_eq = float(np.sqrt(((1 + phi) / 2).sum() / np.pi))
        reads.append((r_eq, (rho[r < r_eq - INSIDE].mean() - rho[r > r_eq + OUTSIDE].mean()) / 3.0))
    return tuple(np.mean(reads, axis=0))


@dataclasses.dataclass
class LaplaceFits:
    """sigma of the three fits (module docstring), delta (lu), the intercept c, and R^2 of each fit."""

    origin: float
    intercept: float
    c: float
    tolman: float
    delta: float
    r2_origin: float
    r2_intercept: float
    r2_tolman: float


def _r2(y, fit) -> float:
    ss = float(((y - y.mean()) ** 2).sum())
    return 1.0 - float(((y - fit) ** 2).sum()) / ss if ss > 0 else 1.0


def laplace_fits(radii, jumps) -> LaplaceFits:
    """The three fits of dp against R (at least three radii)."""
    R, dp = np.asarray(radii, float), np.asarray(jumps, float)
    inv = 1.0 / R
    origin = float(inv @ dp / (inv @ inv))
    slope, c = np.polyfit(inv, dp, 1)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([inv, inv**2]), dp, rcond=None)
    return LaplaceFits(
        origin=origin,
        intercept=float(slope),
        c=float(c),
        tolman=float(a),
        delta=float(b / a),
        r2_origin=_r2(dp, origin * inv),
        r2_intercept=_r2(dp, slope * inv + c),
        r2_tolman=_r2(dp, a * inv + b * inv**2),
    )


def measure(params: FluidParameters, radii=(10, 15, 20, 30), steps: int = RELAX_STEPS) -> tuple[LaplaceFits, list]:
    """(fits, [(R, dp), ...]) of static droplets of ``radii`` (initial, lu) under ``params``."""
    pairs = [pressure_jump(params, r, steps) for r in radii]
    return laplace_fits(*zip(*pairs)), pairs

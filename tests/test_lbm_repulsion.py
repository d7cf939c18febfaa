"""Near-contact repulsion: two droplets pressed together coalesce without it and stay apart with it."""

import numpy as np
from conftest import disk_phi
from scipy import ndimage

from lbm.parameters import FluidParameters
from lbm.solver import ColorGradientSolver

SHAPE = (80, 160)


def _press_together(A_h, steps=5000, G=2e-5):
    """Two R = 16 droplets, 8 lu apart, each pushed toward the other by a force G on its dispersed phase."""
    s = ColorGradientSolver(SHAPE, FluidParameters(A=0.01, beta=0.7, A_h=A_h, h_min=3))
    s.set_state(disk_phi(SHAPE, [(60, 40), (100, 40)], 16))
    x = np.arange(SHAPE[1])[None, :]
    counts, films = [], []
    for _ in range(steps // 100):
        phi = s.phi
        push = np.where(x < SHAPE[1] // 2, G, -G) * (1 + phi) / 2
        s.set_force_field(push, np.zeros_like(push))
        s.step(100)
        phi = s.phi
        counts.append(ndimage.label(phi > 0)[1])
        films.append(_film_on_axis(phi[SHAPE[0] // 2]))
    return counts, films


def _film_on_axis(row):
    """Number of continuous-phase nodes between the two droplets on the line of centres (0 if merged)."""
    inside = np.flatnonzero(row > 0)
    gaps = np.diff(inside) - 1
    return int(gaps.max()) if gaps.size else 0


def test_droplets_pressed_together_coalesce_without_repulsion():
    counts, _ = _press_together(A_h=0.0)
    assert counts[0] == 2
    assert counts[-1] == 1


def test_near_contact_repulsion_keeps_a_film_between_pressed_droplets():
    counts, films = _press_together(A_h=0.02)
    assert all(c == 2 for c in counts)
    assert min(films) >= 1

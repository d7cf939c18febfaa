"""Near-contact repulsion: two droplets pressed together coalesce without it and stay apart with it."""

import numpy as np
from conftest import disk_phi
from scipy import ndimage

from lbm.parameters import FluidParameters
from lbm.solver import ColorGradientSolver

SHAPE = (80, 160)


def _press_together(A_h, steps=5000, G=2e-5, h_min=3):
    """Two R = 16 droplets, 8 lu apart, each pushed toward the other by a force G on its dispersed phase."""
    s = ColorGradientSolver(SHAPE, FluidParameters(A=0.01, beta=0.7, A_h=A_h, h_min=h_min))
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


def _axis_hits(row, h_min):
    """Nodes of a row across two droplets side by side that the near-contact search must mark (float64,
    the normal exactly along the axis): an interface node whose march away from its droplet first dips 0.1
    below its phi and then climbs back above it within h_min nodes."""
    hits = np.zeros(row.size, bool)
    grad = np.gradient(row)
    for x in range(1, row.size - 1):
        p0 = row[x]
        if abs(p0) >= 0.9 or grad[x] == 0:
            continue
        step = -int(np.sign(grad[x]))  # away from the droplet this node belongs to
        pmin = p0
        for k in range(1, h_min + 1):
            p = row[x + k * step]
            pmin = min(pmin, p)
            if pmin < p0 - 0.1 and p > p0:
                hits[x] = True
                break
    return hits


def test_repulsion_acts_on_every_interface_node_in_contact_on_the_line_of_centres():
    """The velocity of equilibrium at rest is 0.5 F / rho: the repulsion force itself. On the
    line of centres the normals lie exactly along x, and the nodes pushed there are those the same search
    finds in float64 (centres off the lattice nodes, so that no phi ties another exactly)."""
    a_h, h_min = 0.05, 4
    s = ColorGradientSolver(SHAPE, FluidParameters(A=0.0, beta=0.7, A_h=a_h, h_min=h_min))
    phi0 = disk_phi(SHAPE, [(62.3, 40), (97.6, 40)], 16)  # a 3.3 lu film near x = 80, symmetric about y = 40
    s.set_state(phi0)
    s.step(0)  # the read-out alone: u of the initial state, with its half force
    ux, uy = s.velocity
    axis = SHAPE[0] // 2
    expected = _axis_hits(phi0[axis], h_min)
    hits = np.flatnonzero(expected)
    assert hits.min() < 80 < hits.max()  # nodes of both interfaces facing the film
    pushed = np.abs(ux[axis]) > 1e-6
    np.testing.assert_array_equal(pushed, expected)
    assert np.abs(uy[axis]).max() < 1e-7  # the symmetric row: no force across it


def _merges_under(G, A_h, h_min):
    counts, _ = _press_together(A_h, G=G, h_min=h_min)
    return counts[-1] == 1


def test_the_documented_limit_of_the_repulsion():
    """docs/solver.md's table: at A_h 0.02 two R = 16 droplets hold against G = 1.25e-4 per node with h_min 3 and merge
    at 1.5e-4; with h_min 5 they hold at 5.5e-4. Checked just inside each side of the limit."""
    assert not _merges_under(1.1e-4, 0.02, 3)
    assert _merges_under(1.8e-4, 0.02, 3)
    assert not _merges_under(5.0e-4, 0.02, 5)
    assert _merges_under(6.5e-4, 0.02, 5)

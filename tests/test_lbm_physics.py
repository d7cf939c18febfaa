"""Physics of the colour-gradient solver against analytic results (CPU, small domains)."""

import numpy as np
import pytest
from conftest import disk_phi, interface_phi

from lbm.parameters import FluidParameters
from lbm.solver import ColorGradientSolver


def _static_droplet(R, params, steps):
    n = int(2 * R + 40)
    s = ColorGradientSolver((n, n), params)
    s.set_state(disk_phi((n, n), [(n / 2, n / 2)], R))
    s.step(steps)
    return s, n


# the grid points where the fits were furthest from the stated sigma (benchmarks.laplace: 36 points of
# tau_d, tau_c, beta, sigma independent of A; BENCHMARKS.md): the thickest interfaces
@pytest.mark.parametrize("tau_d, tau_c, A, beta", [(1.3, 0.7, 0.02, 0.5), (0.7, 0.7, 0.005, 0.3)])
def test_laplace_law_gives_the_stated_surface_tension(tau_d, tau_c, A, beta):
    from lbm.laplace import measure

    params = FluidParameters(tau_dispersed=tau_d, tau_continuous=tau_c, A=A, beta=beta)
    fits, pairs = measure(params, radii=(10, 15, 20, 30))
    stated = params.surface_tension
    # the flat interface's tension (the curvature term fitted apart) and the plain fit through the origin
    assert fits.tolman == pytest.approx(stated, rel=0.05) and fits.r2_tolman >= 0.99
    assert fits.origin == pytest.approx(stated, rel=0.05)
    # a diffuse interface pulls a little inside its equimolar radius: dp R / sigma = 1 + delta / R, delta > 0
    assert 0.1 < fits.delta < 1.5
    ratios = [dp * r / stated for r, dp in pairs]
    assert all(a > b for a, b in zip(ratios, ratios[1:])) and abs(ratios[-1] - 1) < 0.02


def test_float32_colour_masses_drift_less_than_1e_6_over_10000_steps():
    # a static droplet in a periodic box: the rounding repeats at every step, so any bias adds up
    # linearly (1.1e-5 in 3000 steps before the rest populations took each colour's remainder)
    shape = (64, 64)
    s = ColorGradientSolver(shape, FluidParameters(A=0.01, beta=0.7, tau_dispersed=1.6))
    s.set_state(disk_phi(shape, [(32, 32)], 12))
    m0 = np.array(s.colour_masses())
    s.step(10000)
    assert np.all(np.abs(np.array(s.colour_masses()) / m0 - 1) < 1e-6)


def test_mass_of_each_colour_is_conserved_over_2000_steps():
    shape = (64, 96)
    s = ColorGradientSolver(shape, FluidParameters(A=0.01, beta=0.7, A_h=0.005))
    s.set_state(disk_phi(shape, [(30, 32), (66, 30)], 13), ux=0.01)
    m0 = np.array(s.colour_masses())
    s.step(2000)
    m1 = np.array(s.colour_masses())
    assert np.all(np.abs(m1 - m0) / m0 < 1e-5)


def _channel(ny_fluid, nx=4):
    """Walls on the first and last row: half-way walls at y = 0.5 and y = ny_fluid + 0.5."""
    ny = ny_fluid + 2
    solid = np.zeros((ny, nx), bool)
    solid[0] = solid[-1] = True
    y = np.arange(ny, dtype=float)
    return solid, y, 0.5, ny - 1.5


def test_single_phase_poiseuille_profile_matches_parabola():
    solid, y, y0, y1 = _channel(32)
    F = 1e-6
    params = FluidParameters(tau_continuous=1.2, tau_dispersed=1.2, A=0.0, body_force=(F, 0.0))
    s = ColorGradientSolver(solid.shape, params, solid=solid)
    s.set_state(-1.0)
    s.step(8000)
    ux, _ = s.velocity
    u = ux[1:-1, 2]
    yy = y[1:-1]
    exact = F / (2 * params.nu_continuous) * (yy - y0) * (y1 - yy)
    assert np.linalg.norm(u - exact) / np.linalg.norm(exact) < 0.01


@pytest.mark.parametrize("tau_inner, tau_outer", [(1.0, 1.0), (1.6, 0.8)])
def test_layered_two_phase_poiseuille_matches_analytic_profile(tau_inner, tau_outer):
    # dispersed layer |y - yc| < a in the middle, continuous phase next to the walls
    solid, y, y0, y1 = _channel(40)
    yc, h, a = (y0 + y1) / 2, (y1 - y0) / 2, 10.0
    F = 1e-6
    params = FluidParameters(tau_dispersed=tau_inner, tau_continuous=tau_outer, A=0.005, beta=0.7, body_force=(F, 0.0))
    s = ColorGradientSolver(solid.shape, params, solid=solid)
    s.set_state(interface_phi(np.abs(y - yc) - a, 1.5)[:, None] * np.ones(solid.shape))
    s.step(10000)
    ux, _ = s.velocity
    u = ux[1:-1, 2]
    d = np.abs(y[1:-1] - yc)
    nu_in, nu_out = params.nu_dispersed, params.nu_continuous
    # shear stress nu du/dy = -F d (rho = 1): parabolas joined at |d| = a
    exact = np.where(
        d >= a, F / (2 * nu_out) * (h**2 - d**2), F / (2 * nu_out) * (h**2 - a**2) + F / (2 * nu_in) * (a**2 - d**2)
    )
    assert np.linalg.norm(u - exact) / np.linalg.norm(exact) < 0.03


def test_spurious_currents_of_a_static_droplet_stay_small():
    # Literature values for colour-gradient models are 1e-4..1e-3 lu/ts at
    # sigma ~ 1e-2; at our sigma = 2.2e-3 (A = 0.01) they scale down with
    # sigma, so we require an order of magnitude below the literature's
    # lower end.
    s, _ = _static_droplet(15, FluidParameters(A=0.01, beta=0.7), 2000)
    ux, uy = s.velocity
    assert np.hypot(ux, uy).max() < 1e-4


@pytest.mark.parametrize("tau, n", [(0.6, 1), (1.0, 7), (1.7, 40)])
def test_velocity_is_read_at_the_same_time_as_rho_and_phi(tau, n):
    """A periodic box at rest pushed by a uniform force F: Guo's scheme adds F to the momentum every step, so
    after n steps the fluid's velocity is (n + 1/2) F / rho (the half force of the read-out), rho stays 1 and
    the momentum is exact; a velocity kept from the last collision would read (n - 1/2) F / rho."""
    F = 1e-4
    rounding = 3e-7  # float32 populations ~0.11 hold u to ~40 of their ulps (7.5e-9), far below F
    s = ColorGradientSolver(
        (16, 24), FluidParameters(tau_continuous=tau, tau_dispersed=tau, A=0.0, body_force=(F, 0.0))
    )
    s.set_state(-np.ones((16, 24)))
    ux, uy = s.velocity
    np.testing.assert_allclose(ux, 0.5 * F, rtol=1e-4, atol=2e-9)  # at rest: the half force alone
    s.step(n)
    ux, uy = s.velocity
    np.testing.assert_allclose(s.rho, 1.0, rtol=1e-6)
    np.testing.assert_allclose(ux, (n + 0.5) * F, rtol=0, atol=rounding)
    assert np.abs(uy).max() < rounding

"""Velocity inlets and pressure outlets: each fluid enters at exactly the prescribed rate.

The inlet is bounce-back with the imposed momentum (see ``lbm.kernels``):
each inlet node delivers rho0 u_x of mass per step, (1 + phi)/2 of it
dispersed, whatever the pressure in front of it.
"""

import numpy as np
import pytest

from benchmarks.inlet import dispersed_delivery
from lbm.parameters import FluidParameters
from lbm.solver import ColorGradientSolver


def _channel(ny, nx, u, phi_in, tau_d=1.0, tau_c=1.0, A=0.04):
    solid = np.zeros((ny, nx), bool)
    solid[0] = solid[-1] = True
    inlet = np.zeros((ny, nx), bool)
    inlet[1:-1, 0] = True
    outlet = np.zeros((ny, nx), bool)
    outlet[1:-1, -1] = True
    params = FluidParameters(tau_dispersed=tau_d, tau_continuous=tau_c, A=A, beta=0.7)
    s = ColorGradientSolver((ny, nx), params, solid=solid, inlet={"mask": inlet, "ux": u, "phi": phi_in}, outlet=outlet)
    return s, solid


@pytest.mark.parametrize("u, tau_d, tau_c", [(0.01, 1.0, 1.0), (0.04, 0.6, 1.5), (0.02, 1.5, 0.6)])
def test_a_partly_dispersed_inlet_feeds_exactly_the_prescribed_dispersed_mass(u, tau_d, tau_c):
    ny, nx, steps = 42, 160, 1500
    phi_in = -np.ones((ny, nx))
    phi_in[14:28, 0] = 1.0  # a jet of dispersed phase on 14 of the 40 rows
    s, solid = _channel(ny, nx, u, phi_in, tau_d, tau_c)
    s.set_state(-1.0, ux=np.where(solid, 0.0, u))
    m0 = np.array(s.colour_masses())
    s.step(steps)
    m1 = np.array(s.colour_masses())
    assert s.phi[17:25, 1].min() > 0.9 and s.phi[:, 100:-1].max() < -0.99  # the jet has not reached the outlet
    prescribed = u * 14 * steps
    assert (m1[0] - m0[0]) / prescribed == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("tau", [0.6, 1.8])
def test_a_plug_inlet_delivers_its_flux_through_every_column_in_steady_flow(tau):
    ny, nx, u = 26, 60, 0.02
    s, _ = _channel(ny, nx, u, -1.0, tau, tau, A=0.0)
    s.set_state(-1.0)
    s.step(8000)
    ux, _ = s.velocity
    flux = (s.rho[1:-1] * ux[1:-1]).sum(axis=0)[1:-1]  # mass per step through each fluid column
    assert np.abs(flux / (u * (ny - 2)) - 1).max() < 0.005


def test_inlet_and_outlet_nodes_show_the_colour_gradient_what_they_impose_not_the_opposite_edge():
    ny, nx, u = 42, 120, 0.02
    phi_in = -np.ones((ny, nx))
    phi_in[14:28, 0] = 1.0
    s, solid = _channel(ny, nx, u, phi_in)
    s.set_state(np.where(np.arange(nx)[None, :] > 80, 1.0, -1.0) * np.ones((ny, 1)))  # dispersed at the outlet
    s.step(200)
    phi = s.phi
    assert np.array_equal(phi[1:-1, 0], phi_in[1:-1, 0].astype(np.float32))
    # the outlet repeats its upstream neighbour (one step late), not the inlet's jet wrapped round
    assert np.abs(phi[1:-1, -1] - phi[1:-1, -2]).max() < 0.05
    assert phi[1:-1, -1].min() > 0.9


@pytest.mark.parametrize(
    "layout, width, u_max",
    [("jet", 0.1, 0.05), ("jet", 0.3, 0.01), ("jet", 0.6, 0.05), ("jet", 1.0, 0.01)]
    + [("nozzle", 0.1, 0.01), ("nozzle", 0.3, 0.05), ("nozzle", 1.0, 0.03)],
)
def test_an_inlet_of_any_width_and_speed_delivers_the_prescribed_dispersed_mass(layout, width, u_max):
    """Issue 36's inlet grid (the full grid: benchmarks/inlet.py): within 0.5 % after 2000 steps (to 1e-6)."""
    assert abs(dispersed_delivery(width, u_max, layout=layout)) < 1e-6

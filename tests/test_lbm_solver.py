"""Solver API: parameter validation, instability detection, checkpoints, image-order read-out."""

import numpy as np
import pytest
from conftest import disk_phi

from lbm.checkpoint import load_checkpoint, save_checkpoint
from lbm.parameters import FluidParameters, ParameterError
from lbm.solver import ColorGradientSolver, InstabilityError


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"tau_dispersed": 0.5}, "tau_dispersed"),
        ({"tau_continuous": 0.3}, "tau_continuous"),
        ({"beta": 0.0}, "beta"),
        ({"beta": 1.5}, "beta"),
        ({"A": -0.1}, "A ="),
        ({"A_h": -0.01}, "A_h"),
        ({"h_min": 0.5}, "h_min"),
    ],
)
def test_unphysical_parameters_are_refused_with_a_clear_message(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        FluidParameters(**kwargs)


def test_inlet_faster_than_mach_limit_is_refused():
    mask = np.zeros((10, 10), bool)
    mask[:, 0] = True
    with pytest.raises(ParameterError, match="exceeds 0.1"):
        ColorGradientSolver((10, 10), FluidParameters(), inlet={"mask": mask, "ux": 0.2, "phi": -1})


def test_wrong_mask_shape_is_refused():
    with pytest.raises(ParameterError, match="shape"):
        ColorGradientSolver((10, 12), FluidParameters(), solid=np.zeros((12, 10), bool))


def test_runaway_velocity_stops_with_step_number():
    s = ColorGradientSolver((8, 8), FluidParameters(body_force=(2e-3, 0.0), check_every=10))
    with pytest.raises(InstabilityError, match=r"unstable at step \d+"):
        s.step(1000)


def test_fields_are_in_image_order():
    # a droplet centred at column 20, row 10 of a 30 x 50 image
    s = ColorGradientSolver((30, 50), FluidParameters())
    s.set_state(disk_phi((30, 50), [(20, 10)], 5))
    phi = s.phi
    assert phi.shape == (30, 50)
    assert np.unravel_index(np.argmax(phi), phi.shape) == (10, 20)


def _channel_solver():
    shape = (40, 60)
    solid = np.zeros(shape, bool)
    solid[0] = solid[-1] = True
    solid[15:25, 30:34] = True  # an obstacle
    inlet = np.zeros(shape, bool)
    inlet[1:-1, 0] = True
    outlet = np.zeros(shape, bool)
    outlet[1:-1, -1] = True
    y = np.arange(shape[0])[:, None] * np.ones(shape)
    params = FluidParameters(A=0.01, A_h=0.01, tau_dispersed=0.9, tau_continuous=1.1)
    s = ColorGradientSolver(
        shape,
        params,
        solid=solid,
        outlet=outlet,
        inlet={"mask": inlet, "ux": 0.02, "phi": np.where(np.abs(y - 20) < 5, 1.0, -1.0)},
    )
    s.set_state(disk_phi(shape, [(45, 12)], 6))
    return s


def test_restored_checkpoint_continues_bit_for_bit(tmp_path):
    a = _channel_solver()
    a.step(150)
    save_checkpoint(a, tmp_path / "ck.h5")
    a.step(150)
    b = load_checkpoint(tmp_path / "ck.h5")
    assert b.step_count == 150
    b.step(150)
    for pa, pb in zip(a.populations(), b.populations()):
        np.testing.assert_array_equal(pa, pb)
    assert a.params == b.params


def test_channel_with_inlet_outlet_and_walls_runs_stably():
    s = _channel_solver()
    s.step(1500)
    ux, uy = s.velocity
    assert np.all(np.isfinite(ux))
    assert ux[~s.solid].mean() > 0.005  # the inlet drives a net flow to the right
    assert np.all(ux[s.solid] == 0)


def test_arch_auto_falls_back_to_the_cpu_without_crashing():
    """--arch auto on a machine without a GPU: no crash (Taichi's own ti.gpu probe segfaults here)."""
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", "from lbm.backend import init; print('ARCH', init('auto'))"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-500:]
    assert out.stdout.split("ARCH")[-1].strip() in ("cpu", "cuda", "vulkan", "metal")


def test_a_lattice_this_machine_cannot_hold_is_refused_with_the_numbers():
    with pytest.raises(ValueError, match=r"a 200000 x 100000 lattice needs about \d+\.\d GB of memory"):
        ColorGradientSolver((100000, 200000), FluidParameters())

"""The node update is written once (lbm/node_model.py) and both kernels run it.

The formulas translate to C (lbm.node_codegen) and run as Taichi functions;
a new scalar parameter is its FluidParameters field and its node_model
entry and use, nothing else: shown here by adding one in a temporary copy
of the package, where the C and the Taichi kernels then agree with each
other and both feel the parameter.
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from lbm import lattice, native_build, node_codegen, node_model

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_every_formula_translates_and_the_kernel_source_holds_them_once():
    source = native_build.kernel_source()
    assert node_codegen.MARKER not in source
    for f in node_model.FORMULAS:
        assert source.count(f"INLINE REAL {f.__name__}(") + source.count(f"INLINE void {f.__name__}(") == 1, f
    assert "INLINE void pair_update(const Lattice *prm, REAL cx," in source


def test_a_formula_outside_the_subset_is_refused_by_name():
    def uses_a_loop(x):
        for _ in range(3):
            x = x * 2.0
        return x

    def two_returns(x):
        if x > 0.0:
            return x
        return -x

    with pytest.raises(node_codegen.NodeModelError, match="uses_a_loop, line .*For"):
        node_codegen.c_functions([uses_a_loop])
    with pytest.raises(node_codegen.NodeModelError, match="two_returns.*exactly one return"):
        node_codegen.c_functions([two_returns])


def test_the_formulas_run_on_numpy_as_written():
    """The same functions give numpy's equilibrium: its moments are rho and rho u."""
    rho, ux, uy = np.array([1.0, 0.9]), np.array([0.05, -0.02]), np.array([0.01, 0.03])
    feq = lattice.equilibrium(rho, ux, uy)
    assert np.allclose(feq.sum(0), rho)
    assert np.allclose((feq * np.array(lattice.CX)[:, None]).sum(0), rho * ux)
    assert np.allclose((feq * np.array(lattice.CY)[:, None]).sum(0), rho * uy)
    none = dict(Fx=0.0, Fy=0.0, gx=0.0, gy=0.0, inv_g=0.0, guo=0.5, uF3=0.0, g=0.0, half_A=0.0, seg=0.0)
    fri, fbi, fro, fbo = node_model.pair_update(
        None,
        1,
        0,
        1 / 9,
        2 / 27,
        1.0,
        0.12,
        0.10,
        r=1.0,
        ux=0.01,
        uy=0.0,
        omega=1.0,
        cR=0.25,
        usq=node_model.kinetic(0.01, 0.0),
        bulk=True,
        **none,
    )
    assert np.isclose(fri + fbi, 1 / 9 * (1 + 3 * 0.01 + 4.5e-4 - 1.5e-4))  # omega = 1: f^eq, split by cR
    assert np.isclose(fri, 0.25 * (fri + fbi)) and np.isclose(fro, 0.25 * (fro + fbo))


CHILD = """
import json, sys
import numpy as np
from lbm.parameters import FluidParameters
from lbm.phase_field import tanh_disks
from lbm.solver import ColorGradientSolver

shape = (40, 80)
solid = np.zeros(shape, bool)
solid[0] = solid[-1] = True
def run(kernel, **p):
    s = ColorGradientSolver(shape, FluidParameters(tau_dispersed=1.2, tau_continuous=0.8, beta=0.7, **p),
                            solid=solid, kernel=kernel)
    s.set_state(tanh_disks(shape, [(25.3, 20.2), (52, 19.6)], [9, 8.4]))
    s.step(40)
    assert s.kernel == kernel
    return np.concatenate([f.ravel() for f in s.populations()])
out = {}
taichi, native = run("taichi", A=0.02, capillary_scale=0.5), run("native", A=0.02, capillary_scale=0.5)
out["kernels"] = float(np.abs(taichi - native).max())
out["felt"] = float(np.abs(native - run("native", A=0.02)).max())
out["same_as_half_A"] = float(np.abs(native - run("native", A=0.01)).max())
print(json.dumps(out))
"""


def test_a_new_parameter_is_a_field_and_a_formula_and_both_kernels_follow_it(tmp_path):
    """docs/solver.md's walkthrough, done: ``capillary_scale`` scales the perturbation. Two files change
    (parameters.py, node_model.py); the C and Taichi kernels then agree on it to float32 rounding, it changes
    the flow, and scaling by 1/2 is halving A."""
    if native_build.load("f32") is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    package = tmp_path / "lbm"
    shutil.copytree(ROOT / "lbm", package, ignore=shutil.ignore_patterns("__pycache__"))
    edits = {
        "parameters.py": (
            "    outlet_rho: float = 1.0\n",
            "    outlet_rho: float = 1.0\n    capillary_scale: float = 1.0\n",
        ),
        "node_model.py": (
            '    "A_h": StepParameter(',
            '    "capillary_scale": StepParameter("scales the perturbation", lambda p: p.capillary_scale),\n'
            '    "A_h": StepParameter(',
        ),
    }
    formula = ("    half_A = 0.5 * prm.A * (", "    half_A = 0.5 * prm.A * prm.capillary_scale * (")
    for name, (old, new) in edits.items():
        text = (package / name).read_text()
        assert text.count(old) == 1, name
        text = text.replace(old, new)
        if name == "node_model.py":
            assert text.count(formula[0]) == 1
            text = text.replace(*formula)
        (package / name).write_text(text)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]), LBTRACK_CACHE=str(tmp_path))
    done = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path
    )  # not from the checkout, whose lbm the working folder would import first
    assert done.returncode == 0, done.stderr[-3000:]
    d = json.loads(done.stdout.strip().splitlines()[-1])
    assert d["kernels"] < 1e-5, d  # as tests/test_lbm_native.py holds the two kernels
    assert d["felt"] > 1e-4, d
    assert d["same_as_half_A"] < 1e-6, d

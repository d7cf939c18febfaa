"""The two CPU kernels agree: the compiled C step (``lbm/native_step.c``) and the Taichi step (``lbm/kernels.py``).

Every physics test runs on the default kernel, which on a CPU with a C
compiler is the native one; the Taichi kernels are what GPUs run. These
tests hold the two to the same populations, step by step, on lattices
that use every branch of the model: walls, an obstacle, a velocity inlet
with a dispersed jet, a pressure outlet, unequal viscosities, the near-
contact repulsion (two droplets 2-3 lu apart), a uniform and a per-node
force. In float64 they agree to rounding (measured 1e-15 after 200
steps); in float32 to the rounding of float32 arithmetic done in another
order (measured ~1e-6).
"""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from lbm import native_build
from lbm.errors import ParameterError
from lbm.parameters import FluidParameters
from lbm.phase_field import tanh_disks
from lbm.solver import ColorGradientSolver

CASES = ("plain", "viscosity ratio", "repulsion", "inlet and outlet", "everything")
SHAPE = (60, 123)


def make(kernel, case, precision="f32"):
    """A solver of one case: a walled channel with an obstacle and three droplets, two of them nearly touching."""
    ny, nx = SHAPE
    solid = np.zeros(SHAPE, bool)
    solid[0] = solid[-1] = True
    solid[20:26, 50:56] = True
    p = dict(tau_dispersed=1.0, tau_continuous=1.0, A=0.01, beta=0.7)
    if case == "viscosity ratio":
        p.update(tau_dispersed=1.3, tau_continuous=0.7)
    if case in ("repulsion", "everything"):
        p.update(A_h=0.02, h_min=3)
    if case == "everything":
        p.update(tau_dispersed=0.8, tau_continuous=1.2, body_force=(1e-6, 0.0))
    inlet = outlet = None
    if case in ("inlet and outlet", "everything"):
        mask = np.zeros(SHAPE, bool)
        mask[1:-1, 0] = True
        jet = np.where(np.abs(np.arange(ny) - 30) < 8, 1.0, -1.0)[:, None] * np.ones((1, nx))
        inlet = {"mask": mask, "ux": 0.02, "phi": jet}
        outlet = np.zeros(SHAPE, bool)
        outlet[1:-1, -1] = True
    s = ColorGradientSolver(
        SHAPE, FluidParameters(**p), solid=solid, inlet=inlet, outlet=outlet, kernel=kernel, precision=precision
    )
    # off-lattice centres and unequal radii: no node sits on a tie of the near-contact search
    s.set_state(tanh_disks(SHAPE, [(30, 15), (70.3, 30.2), (93, 29.6)], [10, 10.6, 10.3]))
    if case == "everything":
        s.set_force_field(np.full(SHAPE, 2e-6), np.zeros(SHAPE))
    return s


def differences(case, precision="f32", steps=(1, 9, 190)):
    """Max |difference| of populations (fluid nodes), phi, u and each colour's mass after each of ``steps``."""
    a, b = make("taichi", case, precision), make("native", case, precision)
    assert (a.kernel, b.kernel) == ("taichi", "native")
    fluid = a.flags == 0
    out = []
    for n in steps:
        a.step(n)
        b.step(n)
        (ra, ba), (rb, bb) = a.populations(), b.populations()
        out.append(
            {
                "f": float(max(np.abs(ra - rb)[:, fluid].max(), np.abs(ba - bb)[:, fluid].max())),
                "phi": float(np.abs(a.phi - b.phi)[fluid].max()),
                "u": float(max(np.abs(p - q).max() for p, q in zip(a.velocity, b.velocity))),
                "mass": float(max(abs(p - q) / p for p, q in zip(a.colour_masses(), b.colour_masses()))),
            }
        )
    return out


@pytest.mark.parametrize("case", CASES)
def test_native_and_taichi_steps_agree_in_float32(case):
    for d in differences(case):
        assert d["f"] < 1e-5 and d["phi"] < 5e-5 and d["u"] < 5e-6 and d["mass"] < 1e-7, d


def test_native_and_taichi_steps_agree_to_rounding_in_float64(tmp_path):
    """Taichi runs one precision per process: float64 in a child."""
    code = (
        f"import json, sys; sys.path.insert(0, {os.path.dirname(__file__)!r}); import test_lbm_native as t; "
        "print(json.dumps({c: t.differences(c, 'f64') for c in t.CASES}))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    for case, rows in json.loads(done.stdout.strip().splitlines()[-1]).items():
        for d in rows:
            assert d["f"] < 1e-12 and d["phi"] < 1e-12 and d["u"] < 1e-12 and d["mass"] < 1e-13, (case, d)


def test_the_repulsion_case_exercises_the_near_contact_search():
    """Without the search the repulsion case would compare nothing the other cases do not."""
    on, off = make("native", "repulsion"), make("native", "plain")
    on.step(50)
    off.step(50)
    assert np.abs(on.populations()[0] - off.populations()[0]).max() > 1e-4


def test_the_kernel_is_chosen_by_argument_then_environment(monkeypatch):
    assert make("auto", "plain").kernel == "native"
    monkeypatch.setenv("LBTRACK_KERNEL", "taichi")
    assert make("auto", "plain").kernel == "taichi"
    assert make("native", "plain").kernel == "native"  # an explicit choice wins
    with pytest.raises(ParameterError, match="kernel 'fortran'"):
        make("fortran", "plain")
    monkeypatch.setenv("LBTRACK_KERNEL", "cuda")
    with pytest.raises(ParameterError, match="LBTRACK_KERNEL 'cuda': choose one of auto, native, taichi"):
        make("auto", "plain")


def test_without_a_compiler_auto_falls_back_to_taichi_and_native_says_why(tmp_path):
    """A fresh process whose PATH holds no compiler and whose cache is empty."""
    code = (
        f"import sys; sys.path.insert(0, {os.path.dirname(__file__)!r}); import test_lbm_native as t; "
        "print(t.make('auto', 'plain').kernel); t.make('native', 'plain')"
    )
    env = {**os.environ, "PATH": str(tmp_path), "LBTRACK_CACHE": str(tmp_path / "cache")}
    env.pop("CC", None)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert done.stdout.strip().splitlines()[-1] == "taichi"
    assert "ParameterError: the native kernels cannot be built here: no C compiler found" in done.stderr


def test_the_library_is_built_once_and_rebuilt_for_other_source_or_flags(tmp_path, monkeypatch):
    monkeypatch.setenv("LBTRACK_CACHE", str(tmp_path))
    first = native_build.build("f32")
    stamp = first.stat().st_mtime_ns
    assert native_build.build("f32") == first and first.stat().st_mtime_ns == stamp  # cached
    edited = tmp_path / "native_step.c"
    edited.write_text(native_build.SOURCE.read_text() + "\n/* an edit */\n")
    monkeypatch.setattr(native_build, "SOURCE", edited)
    second = native_build.build("f32")
    assert second != first
    assert [p.name for p in tmp_path.joinpath("native").iterdir() if not p.name.endswith(".so")] == []
    monkeypatch.setenv(native_build.FLAGS_ENV, "-DAN_EXTRA_FLAG=1")  # LBTRACK_NATIVE_FLAGS: another build
    assert native_build.build("f32") not in (first, second)


def test_a_new_build_removes_the_stale_builds_of_its_library_only(tmp_path, monkeypatch):
    monkeypatch.setenv("LBTRACK_CACHE", str(tmp_path))
    folder = tmp_path / "native"
    folder.mkdir()
    old = time.time() - (native_build.STALE_DAYS + 10) * 86400
    recent = time.time() - (native_build.STALE_DAYS - 10) * 86400
    files = {"native_step-f32-0000000000000000.so": old, "native_step-f32-1111111111111111.so": recent}
    files |= {"native_step-f64-2222222222222222.so": old, "other-3333333333333333.so": old}
    for name, stamp in files.items():
        (folder / name).write_bytes(b"")
        os.utime(folder / name, (stamp, stamp))
    edited = tmp_path / "native_step.c"
    edited.write_text(native_build.SOURCE.read_text() + "\n/* another version */\n")
    monkeypatch.setattr(native_build, "SOURCE", edited)
    built = native_build.build("f32")
    left = sorted(p.name for p in folder.iterdir())
    assert left == sorted([built.name, *list(files)[1:]])  # only the stale f32 build went


def test_the_native_step_does_not_depend_on_the_thread_count(monkeypatch):
    """Rows are split among threads in blocks; each row's update is the same whoever computes it
    (a sweep runs its points on one thread, a user on all cores: the same frames). The step is in
    place, each block pulling the rows at its ends before any thread writes: in the first step 9
    threads give blocks of 6-7 rows (the prologue and epilogue of h_min = 3 meet), 25 threads blocks
    of 2-3 rows (shorter than the rows pulled ahead), 60 threads one row each; later steps split the
    rows by their timings."""
    runs = []
    for threads in ("1", "2", "3", "9", "25", "60"):
        monkeypatch.setenv("LBTRACK_CPU_THREADS", threads)
        s = make("native", "everything")
        s.step(100)
        runs.append(s.populations())
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("itemsize", [4, 8])
def test_population_planes_are_spread_round_the_4k_address_bits(itemsize):
    from lbm.native_lattice import ALIGNMENT, PLANE_SHIFT, plane_stride

    for nodes in (1, 15, 16, 60 * 123, 250 * 850, 250 * 852, 500 * 950, 1 << 20, (1 << 20) + 1):
        stride = plane_stride(nodes, itemsize)
        lines = stride * itemsize // ALIGNMENT
        assert nodes <= stride < nodes + 65 * ALIGNMENT // itemsize
        assert stride * itemsize % ALIGNMENT == 0 and lines % 64 == PLANE_SHIFT
    # 18 consecutive planes (two colours) start on 18 different lines of the 64
    assert len({k * PLANE_SHIFT % 64 for k in range(18)}) == 18


def test_the_populations_are_views_of_one_block_at_the_plane_stride():
    if native_build.load() is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    s = make("native", "plain")
    lat = s._lat
    arrays = [lat.fR[0].array, lat.fB[0].array]
    stride = lat._struct.plane * arrays[0].itemsize
    assert all(a.shape == (9, *SHAPE) and a.strides[0] == stride for a in arrays)
    assert lat.fB[0].array.ctypes.data - lat.fR[0].array.ctypes.data == 9 * stride
    # rows a whole number of lines apart, node x = 1 of every row at the start of a line
    pitch = lat._struct.pitch
    assert SHAPE[1] <= pitch < SHAPE[1] + 16 and all(a.strides[1] == pitch * a.itemsize for a in arrays)
    assert all(a[i, y, 1:].ctypes.data % 64 == 0 for a in arrays for i in range(9) for y in range(SHAPE[0]))
    # one buffer: the step is in place, both buffer indices name the same planes
    assert lat.fR[1] is lat.fR[0] and lat.fB[1] is lat.fB[0]
    assert lat._struct.fR0 == lat._struct.fR1 and lat._struct.fB0 == lat._struct.fB1
    fR, fB = s.populations()  # and what the solver reads back is the lattice's, plane by plane
    np.testing.assert_array_equal(fR, lat.fR[s._cur].array)


def test_the_rows_split_by_their_timings_change_nothing(monkeypatch):
    """The step splits the rows into blocks of equal measured cost (native_step.c: balance_rows), so the
    blocks move from step to step; whatever the timings say, the populations are those of one thread."""
    if native_build.load() is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    monkeypatch.setenv("LBTRACK_CPU_THREADS", "1")
    one = make("native", "everything")
    one.step(60)
    monkeypatch.setenv("LBTRACK_CPU_THREADS", "4")
    s = make("native", "everything")
    cost = s._lat._arrays["row_cost"]
    rng = np.random.default_rng(7)
    splits = set()
    for _ in range(60):
        cost[:] = rng.pareto(0.7, cost.size)  # heavy tails: some blocks of one row, one of most rows
        cost[rng.integers(cost.size)] = 0.0
        splits.add(tuple(np.searchsorted(np.cumsum(cost), np.arange(1, 4) / 4 * cost.sum())))
        s.step(1)
    assert len(splits) > 50  # the rows were split differently nearly every step
    for a, b in zip(one.populations(), s.populations()):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("case", ["plain", "viscosity ratio", "repulsion", "inlet and outlet"])
def test_the_bulk_short_update_gives_the_full_updates_populations(case):
    """Where no force acts, the 16-node vectors with no colour gradient take the node update without the
    terms that vanish there (native_step.c: collide_runs). The populations are the full update's to the
    rounding of float32 sums done in another order: measured 0 to 7e-7 after 300 steps (phi 3e-6, each
    colour's mass 8e-9), where the two kernels differ by 1e-5 (test above)."""
    if native_build.load() is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    short, full = make("native", case), make("native", case)
    full._lat.bulk_update = False
    bulk = []
    for _ in range(12):
        short.step(25)
        full.step(25)
        bulk.append(short._lat.bulk_nodes / short.flags.size)
        assert full._lat.bulk_nodes == 0
    assert min(bulk) > 0.1  # the short update took part in every stretch of steps
    (ra, ba), (rb, bb) = short.populations(), full.populations()
    assert max(np.abs(ra - rb).max(), np.abs(ba - bb).max()) < 5e-6
    assert np.abs(short.phi - full.phi).max() < 2e-5
    assert all(abs(p - q) / p < 1e-7 for p, q in zip(short.colour_masses(), full.colour_masses()))


def test_a_force_keeps_every_node_on_the_full_update():
    if native_build.load() is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    s = make("native", "everything")  # a uniform and a per-node force
    s.step(10)
    assert s._lat.bulk_nodes == 0


def test_the_struct_and_its_mirror_agree_member_by_member_for_a_new_parameter(tmp_path, monkeypatch):
    """A parameter added to node_model.STEP_PARAMETERS (here a dummy, in the middle of the list; kernels holds
    the same dict) reaches the C struct and its ctypes mirror in the same place; a struct whose members are
    swapped (same size, which the size check alone let through) is refused, naming the member."""
    import ctypes

    from lbm import kernels, native_lattice
    from lbm.node_model import StepParameter

    monkeypatch.setenv("LBTRACK_CACHE", str(tmp_path))
    saved = dict(kernels.STEP_PARAMETERS)
    try:
        kernels.STEP_PARAMETERS.clear()  # in place: every module holds this dict
        for name, entry in saved.items():
            kernels.STEP_PARAMETERS[name] = entry
            if name == "A":
                kernels.STEP_PARAMETERS["dummy"] = StepParameter("a parameter the step does not use", lambda p: 0.0)
        assert "REAL A; REAL dummy; REAL tau_interface;" in native_build.preamble("f32")
        lib = ctypes.CDLL(str(native_build.build("f32")))
        mirror = native_lattice._structure(ctypes.c_float)
        assert "dummy" in dict(mirror._fields_)
        native_lattice.check_mirror(lib, mirror)  # every member where the mirror has it
    finally:
        kernels.STEP_PARAMETERS.clear()
        kernels.STEP_PARAMETERS.update(saved)
    swapped = native_build.preamble("f32").replace("REAL beta; REAL bfx;", "REAL bfx; REAL beta;")
    source = swapped + native_build.kernel_source() + native_lattice.c_member_offsets()
    lib = ctypes.CDLL(str(native_build.compile_library(source, "native_step-swapped")))
    mirror = native_lattice._structure(ctypes.c_float)
    assert lib.lb_struct_size() == ctypes.sizeof(mirror)  # the size alone does not tell
    with pytest.raises(RuntimeError, match="Lattice has beta at byte .*, its mirror at"):
        native_lattice.check_mirror(lib, mirror)

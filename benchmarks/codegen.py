"""Why the solver trails lbmpy on a CPU: one D2Q9 BGK node update, Taichi against C, the same arithmetic.

    python -m benchmarks.codegen [--shape 250 848] [--lanes 16] [--json]

Four builds of one single-phase D2Q9 BGK pull step (``benchmarks.bgk_peer``'s node
update and its C transcription; float32, populations as
(9, ny, nx) arrays, interior nodes only, 2 threads), timed alternately in
one process:

* Taichi, one node per loop iteration (as every Taichi kernel of ``lbm/kernels.py`` is written);
* Taichi, ``--lanes`` consecutive nodes along x per iteration (``ti.static``
  unrolled): independent, identical chains that LLVM's SLP vectoriser could
  pack into vector instructions if Taichi ran it;
* C (``cc -O3 -march=native -ffast-math -fopenmp``) with the x loop under
  ``#pragma omp simd``: vectorised, as pystencils/lbmpy generate it;
* the same C without vectorisation (``-fno-tree-vectorize``, no simd pragma).

It also counts the vector float types in the optimised LLVM IR Taichi
generates for its two builds. Needs a C compiler (``cc``) with OpenMP; the
C builds are skipped with a note without one.
"""

import ctypes
import json
import os
import pathlib
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from lbm.lattice import CX, CY, Q, W
from lbtrack.cli_parser import CommandParser, positive_int

C_SOURCE = r"""
#include <stddef.h>
static const int CX[9] = {%(cx)s};
static const int CY[9] = {%(cy)s};
static const float W[9] = {%(w)s};
void bgk_step(const float *restrict f, float *restrict g, int ny, int nx, float omega, int lo, int hi) {
  size_t plane = (size_t)ny * nx;
  #pragma omp parallel for schedule(static)
  for (int y = 1; y < ny - 1; y++) {
    SIMD
    for (int x = lo; x < hi; x++) {
      float v[9];
      for (int i = 0; i < 9; i++) v[i] = f[i * plane + (size_t)(y - CY[i]) * nx + (x - CX[i])];
      float r = 0, jx = 0, jy = 0;
      for (int i = 0; i < 9; i++) { r += v[i]; jx += CX[i] * v[i]; jy += CY[i] * v[i]; }
      float ux = jx / r, uy = jy / r, usq = 1.5f * (ux * ux + uy * uy);
      for (int i = 0; i < 9; i++) {
        float cu = CX[i] * ux + CY[i] * uy;
        g[i * plane + (size_t)y * nx + x] = v[i] + omega * (W[i] * r * (1.f + 3.f * cu + 4.5f * cu * cu - usq) - v[i]);
      }
    }
  }
}
"""


def c_builds(workdir: pathlib.Path) -> dict:
    """name -> bgk_step of the C builds (empty without a C compiler with OpenMP)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        print("note: no C compiler; the C builds are skipped", file=sys.stderr)
        return {}
    src = C_SOURCE % {
        "cx": ", ".join(map(str, CX)),
        "cy": ", ".join(map(str, CY)),
        "w": ", ".join(f"{w:.9g}f" for w in W),
    }
    out = {}
    for name, simd, flags in (
        ("C, vectorised (omp simd)", "#pragma omp simd", []),
        ("C, scalar", "", ["-fno-tree-vectorize", "-fno-tree-slp-vectorize"]),
    ):
        c = workdir / f"bgk_{len(out)}.c"
        c.write_text(src.replace("SIMD", simd))
        lib = c.with_suffix(".so")
        cmd = [
            cc,
            "-O3",
            "-march=native",
            "-ffast-math",
            "-fopenmp",
            "-shared",
            "-fPIC",
            *flags,
            str(c),
            "-o",
            str(lib),
        ]
        if subprocess.run(cmd, capture_output=True).returncode:
            print(f"note: {' '.join(cmd)} failed; the C builds are skipped", file=sys.stderr)
            return {}
        out[name] = ctypes.CDLL(str(lib)).bgk_step
    return out


def taichi_builds(lanes: int, shape):
    """name -> step(f, g) of the two Taichi builds, on (Q, ny, nx) float32 fields."""
    import taichi as ti

    from benchmarks.bgk_peer import _bgk_node  # the same-run peer's node update, on interior nodes

    ny, nx = shape

    @ti.func
    def node(fi: ti.template(), go: ti.template(), omega, y, x):
        _bgk_node(fi, go, omega, y, x, ny, nx, False)

    @ti.kernel
    def one(fi: ti.template(), go: ti.template(), omega: float):
        for y, x in ti.ndrange((1, ny - 1), (lanes, nx - lanes)):
            node(fi, go, omega, y, x)

    @ti.kernel
    def several(fi: ti.template(), go: ti.template(), omega: float):
        for y, b in ti.ndrange((1, ny - 1), (1, nx // lanes - 1)):
            for k in ti.static(range(lanes)):
                node(fi, go, omega, y, b * lanes + k)

    return dict(zip(_taichi_names(lanes), (one, several)))


def _taichi_names(lanes: int) -> list:
    return ["Taichi, 1 node per iteration", f"Taichi, {lanes} nodes per iteration"]


def vector_types_in_ir(lanes: int, shape) -> dict:
    """Vector float types (e.g. '<8 x float>') and scalar fmul counts in Taichi's optimised IR, per build."""
    code = (
        "import sys, numpy as np, taichi as ti\n"
        "ti.init(arch=ti.cpu, cpu_max_num_threads=2, print_kernel_llvm_ir_optimized=True, offline_cache=False)\n"
        "from benchmarks.codegen import taichi_builds\n"
        f"ks = taichi_builds({lanes}, {tuple(shape)})\n"
        f"f = [ti.field(ti.f32, shape=(9, {shape[0]}, {shape[1]})) for _ in range(2)]\n"
        "for k in ks.values(): k(f[0], f[1], 1.0)\n"
        "ti.sync()\n"
    )
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(pathlib.Path(__file__).resolve().parents[1])}
        subprocess.run([sys.executable, "-c", code], cwd=tmp, env=env, capture_output=True, check=True)
        texts = [t for t in (ll.read_text() for ll in sorted(pathlib.Path(tmp).glob("*.ll"))) if " fmul " in t]
        # the kernels are compiled (and their IR written) in the order taichi_builds returns them
        names = _taichi_names(lanes)
        return {
            name: {
                "vector_float_types": sorted(set(re.findall(r"<\d+ x float>", text))),
                "fmul_instructions": text.count(" fmul "),
            }
            for name, text in zip(names, texts)
        }


def main(argv=None) -> int:
    p = CommandParser(prog="python -m benchmarks.codegen", description=__doc__.split("\n\n")[0])
    p.add_argument("--shape", type=positive_int, nargs=2, default=(250, 848), metavar=("NY", "NX"))
    p.add_argument("--lanes", type=positive_int, default=16, help="nodes per iteration of the second Taichi build")
    p.add_argument("--steps", type=positive_int, default=50)
    p.add_argument("--repeats", type=positive_int, default=7)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    import taichi as ti

    ti.init(arch=ti.cpu, cpu_max_num_threads=2)
    ny, nx = args.shape
    w = np.array(W, np.float32)
    start = np.ascontiguousarray(w[:, None, None] * (1 + 0.01 * np.sin(0.05 * np.arange(nx)))[None, None], np.float32)
    start = np.ascontiguousarray(np.broadcast_to(start, (Q, ny, nx)))
    fields = [ti.field(ti.f32, shape=(Q, ny, nx)) for _ in range(2)]
    arrays = [start.copy(), start.copy()]
    for fld in fields:
        fld.from_numpy(start)
    steps = {}
    for name, kernel in taichi_builds(args.lanes, args.shape).items():

        def advance(kernel=kernel):
            for s in range(args.steps):
                kernel(fields[s % 2], fields[1 - s % 2], 1.0)
            ti.sync()

        steps[name] = advance
    with tempfile.TemporaryDirectory() as tmp:
        lo, hi = args.lanes, nx - args.lanes
        for name, fn in c_builds(pathlib.Path(tmp)).items():
            ptr = [ctypes.c_void_p(a.ctypes.data) for a in arrays]

            def run(fn=fn, ptr=ptr):
                for s in range(args.steps):
                    fn(ptr[s % 2], ptr[1 - s % 2], ny, nx, ctypes.c_float(1.0), lo, hi)

            steps[name] = run
        timing = {name: [] for name in steps}
        for fn in steps.values():
            fn()  # compile and warm up
        for _ in range(args.repeats):
            for name, fn in steps.items():
                t = time.perf_counter()
                fn()
                timing[name].append(ny * nx * args.steps / (time.perf_counter() - t) / 1e6)
    rows = [
        {"build": name, "mlups_median": round(statistics.median(v), 1), "mlups_best": round(max(v), 1)}
        for name, v in timing.items()
    ]
    ir = vector_types_in_ir(args.lanes, args.shape)
    result = {"shape": [nx, ny], "threads": 2, "builds": rows, "taichi_llvm_ir": ir}
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print("| build | MLUPS median | best |\n|---|---|---|")
        for r in rows:
            print(f"| {r['build']} | {r['mlups_median']} | {r['mlups_best']} |")
        for name, info in ir.items():
            print(
                f"{name}: vector float types {info['vector_float_types'] or 'none'}, {info['fmul_instructions']} fmul"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The memory floor of the native step: its pull of 18 population planes, copied and nothing else.

    python -m benchmarks.memory_floor [--shape 850 250] [--repeats 7]

``benchmarks/pull_copy.c`` reads the 18 planes at each interior node's
neighbours and writes them back, every plane of a node in one vector loop,
rows over the same threads as the solver, on the native lattice's plane
layout (``lbm.native_lattice.plane_stride``): the step's traffic with no
arithmetic, served from wherever the lattice lives. Like the step, the copy
works in place, in one buffer (it then reads rows it has partly rewritten:
the values are no copy, the traffic is the step's); ``--two-buffers`` times
it from one buffer to another, as the step ran before it was in place (at
850 x 250 on the AMD EPYC development machine: 31 MB against 15 MB, which
its 32 MB L3 holds). ``benchmarks.lbm`` reports the step's MLUPS as a
fraction of the in-place copy's on the same shape.
"""

from __future__ import annotations

import argparse
import ctypes
import functools
import os
import pathlib
import time

import numpy as np

SOURCE = pathlib.Path(__file__).with_name("pull_copy.c")
BYTES_PER_UPDATE = 144  # 18 float32 read + 18 written


@functools.cache
def _library() -> ctypes.CDLL:
    from lbm import native_build

    source = native_build.preamble("f32") + SOURCE.read_text()  # the step's lattice constants
    lib = ctypes.CDLL(str(native_build.compile_library(source, "pull_copy")))
    lib.pull_copy.restype = None
    lib.pull_copy.argtypes = [ctypes.c_void_p, ctypes.c_void_p] + [ctypes.c_int] * 4
    return lib


def pull_copy_mlups(shape, threads=None, steps=50, repeats=7, in_place=True) -> float:
    """Best MLUPS (lattice nodes a second, ny * nx counted) of the pull copy on ``shape`` = (ny, nx), in
    one buffer (``in_place``) or alternating between two."""
    from lbm.native_lattice import aligned_zeros, plane_stride
    from lbtrack.resources import cpu_threads

    ny, nx = shape
    threads = threads or cpu_threads() or os.cpu_count() or 1
    plane = plane_stride(ny * nx, 4)
    planes = aligned_zeros((36, plane), np.float32)  # fR, fB as NativeLattice lays them out | a second buffer
    planes[:18] = np.random.default_rng(0).random((18, plane), np.float32)
    src = planes.ctypes.data
    dst = src if in_place else src + 18 * plane * 4
    lib = _library()
    t = time.perf_counter()
    while time.perf_counter() - t < 0.5:  # warm up: page in the buffers, wake the threads and the cores
        lib.pull_copy(src, dst, ny, nx, plane, threads)
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for k in range(steps):  # alternate the buffers (in place: the same)
            a, b = (src, dst) if k % 2 == 0 else (dst, src)
            lib.pull_copy(a, b, ny, nx, plane, threads)
        best = min(best, time.perf_counter() - t)
    return ny * nx * steps / best / 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.memory_floor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--shape", nargs=2, type=int, default=[850, 250], metavar=("NX", "NY"))
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--two-buffers", action="store_true", help="copy between two buffers, not in place")
    args = ap.parse_args(argv)
    nx, ny = args.shape
    mlups = pull_copy_mlups((ny, nx), repeats=args.repeats, in_place=not args.two_buffers)
    where = "two buffers" if args.two_buffers else "in place"
    print(
        f"pull copy {nx}x{ny}, {where}: {mlups:.1f} MLUPS, {mlups * BYTES_PER_UPDATE / 1e3:.1f} GB/s "
        f"({BYTES_PER_UPDATE} B a node: 18 planes read, 18 written), {1e3 / mlups:.2f} ns a node"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""MLUPS of the full two-phase step (repulsion on) against the memory roofline.

    python -m benchmarks.lbm [--arch cpu] [--json]

Three workloads, each timed over repeats (median and best reported, since
shared machines are noisy):

* ``simple``: the simple-channel geometry (850x250, nozzle) with a train of
  droplets on its axis, as in its frames;
* ``tapered``: the tapered-channel geometry (950x500) with its initial dense
  emulsion (area fraction 0.6); about a third of its nodes are walls, which
  cost almost nothing, so ``mflups`` (fluid nodes only) is given too;
* ``dense``: a stress case, a dense emulsion filling a straight 850x250
  channel with a body force, interface nodes nearly everywhere;
* ``large`` (not run by default): the dense case at 2000x1000, a 144 MB
  lattice beyond any L3 here: the stand-in for a machine whose L3 the
  channels' lattices do not fit.

``LBTRACK_NATIVE_FLAGS=-mno-avx512f`` builds the native kernel as an
AVX2-only CPU of this generation runs it; lbmpy's builds (``--peer
lbmpy``) are then made without AVX-512 too.

In the same run the memory floor B (GB/s, read + write) is measured and
the roofline fraction is MLUPS * bytes_per_update / B, with
bytes_per_update = 144: the compulsory traffic of two D2Q9 population sets
(18 float32 read + 18 written). On a CPU, B is ``benchmarks.memory_floor``:
the step's own pull of the 18 planes, copied in place without arithmetic,
on the workload's shape and threads (a 15-34 MB lattice lives partly in
cache there, so a DRAM copy would be the wrong yardstick); on a GPU, a
Taichi copy of 2 x 256 MiB. ``bandwidth_from`` says which.

Because shared machines drift 2-3x from hour to hour, each repeat is
followed by the same number of steps of a single-phase D2Q9 BGK Taichi
kernel on the same shape (benchmarks.bgk_peer: a well-laid-out
single-phase kernel, 44 MLUPS on the 2-core development machine when it
was first measured); ``ratio_to_peer`` is the median of the back-to-back
ratios. The solver's 30 MLUPS target against that 44 MLUPS peer is a
ratio of 0.68.

``--peer lbmpy`` times lbmpy's conservative Allen-Cahn two-phase model
instead (``benchmarks/lbmpy_peer.py``, its fastest sane CPU build, the same
shape and thread count, run in its own venv made by ``make peer-venv``)
alternately with this solver: each JSON result carries ``peer``,
``peer_build``, ``peer_mlups`` and ``ratio_to_peer`` (median of the
back-to-back ratios of this solver's MLUPS to the peer's; ``ratio_range``
gives their least and greatest, for either peer).

``--warm N`` steps the solver N steps before it is timed (the peer, whose
generated code does the same work at every node whatever the state, starts
from the initial one): the native kernel's work depends on the flow (its
bulk vectors take a shorter update), and a default run spends most of its
30000-40000 steps far from the initial state. Each result carries
``warm_steps``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import time

import numpy as np

from lbtrack.cli_parser import non_negative_int

from .memory_floor import BYTES_PER_UPDATE, pull_copy_mlups

WORKLOADS = ("simple", "tapered", "dense", "large")
LARGE = (1000, 2000)  # (ny, nx): the dense case on a 144 MB lattice (in place), beyond the L3 of every machine here


def emulsion(shape, radius=12.0, gap=3.0):
    """Hexagonal packing of tanh droplets (phase field in [-1, 1])."""
    from lbm.phase_field import tanh_disks

    ny, nx = shape
    pitch = 2 * radius + gap
    centres = [
        (cx, cy)
        for j, cy in enumerate(np.arange(radius + 4, ny - radius - 3, pitch * 0.866))
        for cx in np.arange(radius + 2 + (pitch / 2) * (j % 2), nx - radius, pitch)
    ]
    return tanh_disks(shape, centres, np.full(len(centres), radius), width=2.0)


def memory_bandwidth_gbs(arch_real, n=1 << 26, repeats=7) -> float:
    """Copy bandwidth (GB/s, bytes read + written) of a Taichi kernel over 2 x 256 MiB."""
    import taichi as ti

    a = ti.field(arch_real, shape=n)
    b = ti.field(arch_real, shape=n)

    @ti.kernel
    def fill():
        for i in a:
            a[i] = i * 1e-9

    @ti.kernel
    def copy():
        for i in a:
            b[i] = a[i]

    fill()
    copy()
    ti.sync()
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        copy()
        ti.sync()
        best = min(best, time.perf_counter() - t)
    return 2 * 4 * n / best / 1e9


def build(workload, arch, kernel="auto"):
    """Solver and initial phase field of one workload (``kernel``: see ``ColorGradientSolver``; "auto" is
    not passed on, so that ``benchmarks.solver_ab`` can build solvers of checkouts from before it)."""
    import dataclasses

    from lbm.parameters import FluidParameters
    from lbm.phase_field import tanh_disks
    from lbm.scenarios import SimpleChannel, TaperedChannel
    from lbm.solver import ColorGradientSolver

    chosen = {} if kernel == "auto" else {"kernel": kernel}
    if workload in ("dense", "large"):
        shape = (250, 850) if workload == "dense" else LARGE
        solid = np.zeros(shape, bool)
        solid[0] = solid[-1] = True
        params = FluidParameters(A=0.01, beta=0.7, A_h=0.02, h_min=3, body_force=(1e-6, 0.0))
        s = ColorGradientSolver(shape, params, solid=solid, arch=arch, **chosen)
        return s, emulsion(shape)
    sc = SimpleChannel() if workload == "simple" else TaperedChannel()
    inlet, outlet = sc.boundaries()
    ux, uy = sc.inlet_velocity()
    params = dataclasses.replace(sc.params(), check_every=10**9)
    s = ColorGradientSolver(
        sc.shape,
        params,
        solid=sc.solid(),
        outlet=outlet,
        arch=arch,
        **chosen,
        inlet={"mask": inlet, "ux": ux, "uy": uy, "phi": sc.inlet_phi(0)},
    )
    if workload == "simple":
        xs = np.arange(60, sc.nx - 30, 90.0)
        phi = tanh_disks(sc.shape, [(x, sc.ny / 2) for x in xs], np.full(len(xs), 22.0))
    else:
        phi = sc.initial_phase()
    return s, phi


class LbmpyPeer:
    """``benchmarks/lbmpy_peer.py --serve`` in lbmpy's venv: ``mlups(steps)`` times its steps."""

    def __init__(self, shape, phi, python, threads, no_avx512=False):
        import subprocess
        import tempfile

        ny, nx = shape
        self.nodes = nx * ny
        self._phi = tempfile.NamedTemporaryFile(suffix=".npy", delete=False)
        np.save(self._phi, np.asarray(phi, np.float64))
        self._phi.close()
        script = pathlib.Path(__file__).with_name("lbmpy_peer.py")
        cmd = [str(python), str(script), "--serve", "--shape", str(nx), str(ny), "--threads", str(threads)]
        cmd += ["--no-avx512"] if no_avx512 else []
        self.proc = subprocess.Popen(
            [*cmd, "--phi", self._phi.name], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        ready = self.proc.stdout.readline()
        if not ready:
            raise SystemExit(f"lbmpy peer: {' '.join(cmd)} ended before it was ready (see above)")
        info = json.loads(ready)
        self.build, self.tried = info["build"], info["tried"]

    def mlups(self, steps) -> float:
        self.proc.stdin.write(f"{steps}\n")
        self.proc.stdin.flush()
        return self.nodes * steps / float(self.proc.stdout.readline()) / 1e6

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=60)
        pathlib.Path(self._phi.name).unlink(missing_ok=True)


def peer_python(path=None) -> pathlib.Path:
    """The python of lbmpy's venv: ``path``, else ``.peer-venv`` at the repository root."""
    py = pathlib.Path(path) if path else pathlib.Path(__file__).resolve().parent.parent / ".peer-venv/bin/python"
    if not py.exists():
        raise SystemExit(f"no lbmpy venv at {py}: run `make peer-venv` (or pass --peer-python)")
    return py


def without_avx512() -> bool:
    """Whether the native kernel is built as for an AVX2-only CPU (LBTRACK_NATIVE_FLAGS holds -mno-avx512f):
    lbmpy's builds are then made so too, so that the two are compared on the same instructions."""
    from lbm.native_build import FLAGS_ENV

    return "-mno-avx512f" in os.environ.get(FLAGS_ENV, "").split()


def time_step(workload, arch, steps, repeats, peer_kind="bgk", python=None, kernel="auto", warm=0):
    """(solver, MLUPS per repeat, peer MLUPS per repeat, peer): each repeat times the
    two-phase step, then the peer (single-phase BGK or lbmpy) on the same shape.
    ``python``: lbmpy's venv python (``peer_python``), for ``peer_kind`` "lbmpy"."""
    import taichi as ti

    from lbtrack.resources import cpu_threads

    from .bgk_peer import BGKPeer

    s, phi = build(workload, arch, kernel)
    s.set_state(phi)
    s.step(20 + warm)  # compile and warm up, and the --warm steps
    ti.sync()
    threads = cpu_threads() or os.cpu_count()  # Taichi's: the budget, else every core
    peer = BGKPeer(s.shape) if peer_kind == "bgk" else LbmpyPeer(s.shape, phi, python, threads, without_avx512())
    rates, peer_rates = [], []
    try:
        for _ in range(repeats):
            t = time.perf_counter()
            s.step(steps)
            ti.sync()
            rates.append(s.shape[0] * s.shape[1] * steps / (time.perf_counter() - t) / 1e6)
            peer_rates.append(peer.mlups(steps))
    finally:
        if peer_kind == "lbmpy":
            peer.close()
    s.check_stability()
    return s, rates, peer_rates, peer


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.lbm", description=__doc__.split("\n\n")[0])
    p.add_argument("--arch", default="cpu", help="Taichi arch: cpu, cuda, vulkan, metal, auto (default cpu)")
    p.add_argument("--steps", type=int, default=200, help="steps per repeat (default 200)")
    p.add_argument("--repeats", type=int, default=7, help="repeats per shape (default 7)")
    p.add_argument(
        "--warm", type=non_negative_int, default=0, help="steps the solver takes before it is timed (default 0)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    p.add_argument(
        "--peer",
        choices=("bgk", "lbmpy"),
        default="bgk",
        help="timed alternately: our single-phase BGK kernel "
        "(default) or lbmpy's conservative Allen-Cahn two-phase model (needs `make peer-venv`)",
    )
    p.add_argument("--peer-python", help="python of the venv with lbmpy (default .peer-venv/bin/python)")
    p.add_argument(
        "--workloads", nargs="+", choices=WORKLOADS, default=list(WORKLOADS[:3]), help="default: all but large"
    )
    p.add_argument(
        "--kernel",
        choices=("auto", "native", "taichi"),
        default="auto",
        help="what steps the lattice: the C kernels, the Taichi ones, or auto (native on a CPU; default)",
    )
    args = p.parse_args(argv)
    python = peer_python(args.peer_python) if args.peer == "lbmpy" else None  # refused before anything is timed

    from lbm import backend

    arch = backend.init(args.arch)
    dram = None if arch == "cpu" else memory_bandwidth_gbs(backend.real_type())
    results = []
    for workload in args.workloads:
        s, rates, peer_rates, peer = time_step(
            workload, args.arch, args.steps, args.repeats, args.peer, python, args.kernel, args.warm
        )
        arch, shape = s.arch, s.shape
        if dram is None:  # a CPU: the lattice lives in cache; its floor is the step's pull, copied (C)
            bandwidth = pull_copy_mlups(shape) * BYTES_PER_UPDATE / 1e3
            floor_from = "pull copy of this shape in place (C)"
        else:
            bandwidth, floor_from = dram, "Taichi copy of 2 x 256 MiB"
        med = statistics.median(rates)
        ratios = [r / q for r, q in zip(rates, peer_rates)]
        fluid = float((~s.solid).mean())
        r = {
            "workload": workload,
            "arch": arch,
            "kernel": s.kernel,
            "shape": [shape[1], shape[0]],
            "mlups": round(med, 2),
            "mlups_best": round(max(rates), 2),
            "mflups": round(med * fluid, 2),
            "bytes_per_update": BYTES_PER_UPDATE,
            "bandwidth_gbs": round(bandwidth, 2),
            "bandwidth_from": floor_from,
            "roofline_fraction": round(med * 1e6 * BYTES_PER_UPDATE / (bandwidth * 1e9), 3),
            "peer": "bgk" if args.peer == "bgk" else "lbmpy-allen-cahn",
            "peer_mlups": round(statistics.median(peer_rates), 2),
            # median over repeats of (two-phase / peer), each pair timed back to back
            "ratio_to_peer": round(statistics.median(ratios), 3),
            "ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],  # of the pairs: the machine's noise
            "machine": f"{platform.processor() or platform.machine()}",
            "warm_steps": args.warm,
            "native_flags_extra": os.environ.get("LBTRACK_NATIVE_FLAGS", ""),
        }
        if hasattr(s._lat, "bulk_nodes"):  # the native kernel: the share of nodes its last step took as bulk
            r["bulk_fraction"] = round(s._lat.bulk_nodes / (shape[0] * shape[1]), 3)
        if args.peer == "bgk":
            r["peer_bgk_mlups"] = r["peer_mlups"]
        else:
            r["peer_build"], r["peer_builds_tried"] = peer.build, peer.tried
        results.append(r)
        print(
            f"{workload:8s} {arch} {s.kernel} {shape[1]}x{shape[0]}: {med:.1f} MLUPS median ({max(rates):.1f} best, "
            f"{med * fluid:.1f} MFLUPS), "
            f"bandwidth {bandwidth:.1f} GB/s, roofline fraction {r['roofline_fraction']:.2f}; "
            f"{r['peer']} peer {r['peer_mlups']:.1f} MLUPS, ratio {r['ratio_to_peer']:.2f} "
            f"({r['ratio_range'][0]:.2f}-{r['ratio_range'][1]:.2f} over the pairs)"
        )
    if args.json:
        print(json.dumps({"results": results}))


if __name__ == "__main__":
    main()

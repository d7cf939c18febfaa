"""lbmpy's conservative Allen-Cahn two-phase model as a speed peer (a script run in lbmpy's own venv).

    python benchmarks/lbmpy_peer.py --serve --shape NX NY [--threads 2] [--phi FILE.npy]

The peer a CPU user would pick instead of this solver: lbmpy's generated C
for the conservative Allen-Cahn model of Fakhari et al. (PRE 96 053301,
2017): two D2Q9 lattices (phase field and hydrodynamics), weighted MRT,
both stream-pull-collide, OpenMP over ``--threads`` threads, fully
periodic (no walls: the cheapest case for the peer). Equal densities and
viscosities (tau 1), sigma 0.0089 (what A = 0.04, tau 1 give in this
solver), interface width 5, mobility 0.02.

Several builds are tried (float32 and float64 storage, with and without
pystencils' SIMD vectoriser, AVX-512 where the CPU has it, else AVX); a
build counts only if 100 steps from the initial droplets stay finite with
the phase field in [-0.1, 1.1]; the fastest over 50 timed steps is kept.
(With lbmpy 1.3.7 / pystencils 1.3.7 the float32 SIMD build is unstable
from states where the float32 scalar and float64 SIMD builds are not.)

lbmpy 1.3.7 pins sympy <= 1.12.1, older than torch needs, so it lives in
its own venv (``make peer-venv``: ``.peer-venv``), and ``benchmarks.lbm
--peer lbmpy`` runs this file there as a server: after "ready" (one JSON
line naming the build) each line "N" on stdin runs N steps and answers the
seconds they took, so the two codes are timed alternately on one machine.
This file imports only numpy and lbmpy.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

SIGMA = 0.0089
MOBILITY = 0.02
WIDTH = 5


def _instruction_set(no_avx512=False) -> str | None:
    try:
        flags = open("/proc/cpuinfo").read()
    except OSError:
        return None
    return "avx512" if "avx512f" in flags and not no_avx512 else "avx" if " avx2" in flags else None


def _without_avx512() -> None:
    """Every build compiled as for an AVX2-only CPU of this generation (pystencils compiles with -march=native)."""
    from pystencils.cpu.cpujit import get_compiler_config

    config = get_compiler_config()
    config["flags"] += " -mno-avx512f"


class AllenCahnPeer:
    """One build of lbmpy's two-lattice Allen-Cahn model on a periodic (nx, ny) box."""

    def __init__(self, nx, ny, c0, threads, dtype, simd):
        import pystencils as ps
        import sympy as sp
        from lbmpy import LBMConfig, LBMOptimisation, LBStencil, Method, Stencil
        from lbmpy.creationfunctions import create_lb_method, create_lb_update_rule
        from lbmpy.phasefield_allen_cahn.kernel_equations import (
            add_hydrodynamic_force,
            add_interface_tracking_force,
            hydrodynamic_force_assignments,
            initializer_kernel_hydro_lb,
            initializer_kernel_phase_field_lb,
            interface_tracking_force,
        )
        from lbmpy.phasefield_allen_cahn.parameter_calculation import AllenCahnParameters

        self.nx, self.ny = nx, ny
        stencil = LBStencil(Stencil.D2Q9)
        nu = 1.0 / 6.0  # tau = 1
        par = AllenCahnParameters(1.0, 1.0, nu, nu, SIGMA, mobility=MOBILITY, interface_thickness=WIDTH)
        dh = ps.create_data_handling((nx, ny), periodicity=True, default_target=ps.Target.CPU)
        fields = {}
        for name, q in (("g", 9), ("h", 9), ("g_tmp", 9), ("h_tmp", 9), ("u", 2), ("C", 1), ("C_tmp", 1)):
            fields[name] = dh.add_array(name, values_per_cell=q, dtype=dtype, alignment=64)
            dh.fill(name, 0.0, ghost_layers=True)
        g, h, u, C = fields["g"], fields["h"], fields["u"], fields["C"]
        force = sp.symbols("F_:2")
        w_c = par.symbolic_omega_phi
        config_phase = LBMConfig(
            stencil=stencil,
            method=Method.MRT,
            compressible=True,
            zero_centered=False,
            force=force,
            velocity_input=u,
            weighted=True,
            relaxation_rates=[0, w_c, w_c, 1, 1, 1, 1, 1, 1],
            output={"density": fields["C_tmp"]},
            kernel_type="stream_pull_collide",
        )
        config_hydro = LBMConfig(
            stencil=stencil,
            method=Method.MRT,
            compressible=False,
            weighted=True,
            relaxation_rates=[par.omega(C), 1, 1, 1],
            force=force,
            output={"velocity": u},
            kernel_type="stream_pull_collide",
        )
        method_phase = create_lb_method(lbm_config=config_phase)
        method_hydro = create_lb_method(lbm_config=config_hydro)
        self.numbers = par.symbolic_to_numeric_map
        init_h = ps.create_kernel(initializer_kernel_phase_field_lb(method_phase, C, u, h, par)).compile()
        init_g = ps.create_kernel(initializer_kernel_hydro_lb(method_hydro, 1, u, g)).compile()
        dh.cpu_arrays["C"][1:-1, 1:-1] = c0
        dh.cpu_arrays["C_tmp"][1:-1, 1:-1] = c0
        dh.synchronization_function(["C"])()
        dh.run_kernel(init_h, **self.numbers)
        dh.run_kernel(init_g, delta_rho=0.0)

        opt_h = LBMOptimisation(symbolic_field=h, symbolic_temporary_field=fields["h_tmp"])
        phase = create_lb_update_rule(lbm_config=config_phase, lbm_optimisation=opt_h)
        phase = add_interface_tracking_force(phase, interface_tracking_force(C, stencil, par))
        opt_g = LBMOptimisation(symbolic_field=g, symbolic_temporary_field=fields["g_tmp"])
        hydro = create_lb_update_rule(lbm_config=config_hydro, lbm_optimisation=opt_g)
        hydro = add_hydrodynamic_force(
            hydro, hydrodynamic_force_assignments(u, C, method_hydro, par, [0, 0]), C, g, par, config_hydro
        )
        vectorise = None
        if simd:
            vectorise = {"instruction_set": simd, "assume_aligned": True, "assume_inner_stride_one": True}
        types = {"data_type": "float32", "default_number_float": "float32"} if dtype == np.float32 else {}
        cfg = ps.CreateKernelConfig(target=ps.Target.CPU, cpu_openmp=threads, cpu_vectorize_info=vectorise, **types)
        self.phase = ps.create_kernel(phase, config=cfg).compile()
        self.hydro = ps.create_kernel(hydro, config=cfg).compile()
        self.dh = dh
        self.sync_phase = dh.synchronization_function(["C", "h"])
        self.sync_hydro = dh.synchronization_function(["C", "g"])

    def step(self, n: int) -> None:
        dh = self.dh
        for _ in range(n):
            self.sync_phase()
            dh.run_kernel(self.phase, **self.numbers)
            dh.swap("C", "C_tmp")
            dh.swap("h", "h_tmp")
            self.sync_hydro()
            dh.run_kernel(self.hydro, **self.numbers)
            dh.swap("g", "g_tmp")

    def sane(self) -> bool:
        c = self.dh.cpu_arrays["C"][1:-1, 1:-1]
        return bool(np.all(np.isfinite(c)) and c.min() > -0.1 and c.max() < 1.1)

    def seconds(self, n: int) -> float:
        t = time.perf_counter()
        self.step(n)
        return time.perf_counter() - t


def best_build(nx, ny, c0, threads, no_avx512=False):
    """(peer, build name, every build tried): the fastest build whose 100 steps stay sane.

    Each build is timed over 50 steps after 50 warm-up steps, sane or not,
    so the note can say how fast a build that fails would have been.
    """
    simd = _instruction_set(no_avx512)
    if no_avx512:
        _without_avx512()
    candidates = [("float32", np.float32, simd), ("float32", np.float32, None), ("float64", np.float64, simd)]
    best, tried = None, []
    for label, dtype, isa in candidates:
        name = {"dtype": label, "simd": isa, "threads": threads} | ({"avx512": False} if no_avx512 else {})
        try:
            peer = AllenCahnPeer(nx, ny, c0, threads, dtype, isa)
            peer.step(50)
            mlups = nx * ny * 50 / peer.seconds(50) / 1e6
        except Exception as e:  # a build pystencils cannot vectorise or compile
            tried.append({**name, "mlups": None, "sane": False, "why": f"{type(e).__name__}: {str(e)[:120]}"})
            continue
        sane = peer.sane()
        tried.append({**name, "mlups": round(mlups, 1), "sane": sane})
        if not sane:
            tried[-1]["why"] = "unstable: the phase field left [-0.1, 1.1] within 100 steps"
        elif best is None or mlups > best[1]:
            best = (peer, mlups, name)
    if best is None:
        raise RuntimeError(f"no lbmpy build ran: {tried}")
    return best[0], best[2], tried


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--serve", action="store_true", help="answer 'N' lines on stdin with the seconds of N steps")
    ap.add_argument("--shape", type=int, nargs=2, metavar=("NX", "NY"), required=True)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--phi", help="initial phase field, .npy (ny, nx) in [-1, 1] (default: a row of droplets)")
    ap.add_argument(
        "--no-avx512",
        action="store_true",
        help="build as for an AVX2-only CPU: pystencils' AVX vectoriser, -mno-avx512f (as LBTRACK_NATIVE_FLAGS)",
    )
    args = ap.parse_args(argv)
    nx, ny = args.shape
    if args.phi:
        phi = np.load(args.phi)
    else:
        y, x = np.mgrid[0:ny, 0:nx]
        phi = -np.ones((ny, nx))
        for cx in range(60, nx - 30, 90):
            phi = np.maximum(phi, np.tanh((22.0 - np.hypot(x - cx, y - ny / 2)) / 2.0))
    c0 = ((1.0 + np.asarray(phi, float)) / 2.0).T  # lbmpy indexes (x, y)
    peer, build, tried = best_build(nx, ny, c0, args.threads, args.no_avx512)
    print(json.dumps({"ready": True, "build": build, "tried": tried}), flush=True)
    if not args.serve:
        print(f"{nx}x{ny}: {nx * ny * 200 / peer.seconds(200) / 1e6:.1f} MLUPS ({build})")
        return 0
    for line in sys.stdin:
        if not line.strip():
            break
        print(f"{peer.seconds(int(line))!r}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

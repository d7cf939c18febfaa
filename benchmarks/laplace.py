"""Laplace's law over the parameter grid: the solver's stated surface tension against its measured one.

    python -m benchmarks.laplace [--jobs 2] [--json out.json]           # the full grid, 144 points
    python -m benchmarks.laplace --tau 1.3 0.7 --beta 0.5 --A 0.02      # one point or a sub-grid

The grid of issue 36: tau_dispersed, tau_continuous in {0.7, 1.0, 1.3},
beta in {0.3, 0.5, 0.7, 0.99}, A in {0.005, 0.01, 0.02, 0.04}; at each point
static droplets of radii 10, 15, 20 and 30 lu (lbm.laplace: relaxed 3000
steps, the jump averaged over 40 reads 25 steps apart), fitted through the
origin, with a free intercept, and with the curvature correction
dp = sigma (1/R + delta/R^2). Each fit's sigma is printed as a ratio to
``FluidParameters.surface_tension``; the Markdown table goes into BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import pathlib
import time
from concurrent.futures import ProcessPoolExecutor

TAUS = (0.7, 1.0, 1.3)
BETAS = (0.3, 0.5, 0.7, 0.99)
AMPLITUDES = (0.005, 0.01, 0.02, 0.04)
RADII = (10, 15, 20, 30)


def point(tau_d: float, tau_c: float, beta: float, A: float) -> dict:
    """The fits at one grid point, as ratios to the stated sigma (and delta in lu)."""
    import os

    os.environ.setdefault("LBTRACK_CPU_THREADS", "1")  # one point per process: no oversubscription
    from lbm.laplace import measure
    from lbm.parameters import FluidParameters

    params = FluidParameters(tau_dispersed=tau_d, tau_continuous=tau_c, A=A, beta=beta)
    t = time.perf_counter()
    fits, pairs = measure(params, RADII)
    stated = params.surface_tension
    return {
        "tau_d": tau_d,
        "tau_c": tau_c,
        "beta": beta,
        "A": A,
        "stated": stated,
        "origin": fits.origin / stated,
        "intercept": fits.intercept / stated,
        "tolman": fits.tolman / stated,
        "delta": fits.delta,
        "r2_intercept": fits.r2_intercept,
        "r2_tolman": fits.r2_tolman,
        "dp_R_over_sigma": [dp * r / stated for r, dp in pairs],
        "seconds": time.perf_counter() - t,
        **{f"fit_{k}": v for k, v in dataclasses.asdict(fits).items()},
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.laplace", description=__doc__.split("\n\n")[0])
    p.add_argument("--tau", nargs=2, type=float, metavar=("TAU_D", "TAU_C"), help="one viscosity pair only")
    p.add_argument("--beta", type=float, nargs="+", default=list(BETAS))
    p.add_argument("--A", type=float, nargs="+", default=list(AMPLITUDES))
    p.add_argument("--jobs", type=int, default=2, help="points measured at once (default 2)")
    p.add_argument("--json", type=pathlib.Path)
    args = p.parse_args(argv)
    taus = [tuple(args.tau)] if args.tau else list(itertools.product(TAUS, TAUS))
    grid = [(td, tc, b, a) for (td, tc) in taus for b in args.beta for a in args.A]
    rows = []
    print("| tau_d | tau_c | beta | A | origin | intercept (R^2) | tolman | delta (lu) | R^2 | dp R / sigma, R 10-30 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with ProcessPoolExecutor(args.jobs) as pool:
        for r in pool.map(point, *zip(*grid)):
            rows.append(r)
            print(
                f"| {r['tau_d']} | {r['tau_c']} | {r['beta']} | {r['A']} | {r['origin']:.3f} | "
                f"{r['intercept']:.3f} ({r['r2_intercept']:.4f}) | {r['tolman']:.3f} | {r['delta']:.2f} | "
                f"{r['r2_tolman']:.4f} | {' '.join(f'{v:.3f}' for v in r['dp_R_over_sigma'])} |",
                flush=True,
            )
    worst = {k: max(abs(r[k] - 1) for r in rows) for k in ("origin", "intercept", "tolman")}
    print("largest |sigma_fit / sigma_stated - 1|: " + ", ".join(f"{k} {v:.3f}" for k, v in worst.items()))
    if args.json:
        args.json.write_text(json.dumps({"radii": RADII, "points": rows, "worst": worst}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

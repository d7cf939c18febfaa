"""Where the Taichi kernels' step spends its time: each of its three passes timed alone.

    python -m benchmarks.solver_passes [--workload simple|tapered|dense] [--steps 100]

The step is one kernel of three parallel loops (moments, collision,
bounce-back, see ``lbm.kernels``; the native kernel fuses them into one
sweep); here each loop runs in a kernel of its
own on the same state, and its rate is given as MLUPS-equivalent and as a
share of the whole step's time (the shares add up to about 100 %). Median
of five repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.solver_passes", description=__doc__.split("\n\n")[0])
    ap.add_argument("--workload", choices=("simple", "tapered", "dense"), default="simple")
    ap.add_argument("--steps", type=int, default=100, help="launches per repeat (default 100)")
    args = ap.parse_args(argv)

    import taichi as ti

    from lbm import backend

    from .lbm import build

    backend.init("cpu")
    s, phi = build(args.workload, "cpu", kernel="taichi")  # the passes of the Taichi kernels
    s.set_state(phi)
    s.step(20)
    lat = s._lat

    @ti.kernel
    def moments_only():
        lat.moments(0)

    @ti.kernel
    def collision_only():
        lat.collide_stream(0, 1, False)

    @ti.kernel
    def bounce_back_only():
        lat.bounce_back(1)
        lat.inlet_bounce_back(1)

    def rate(launch):
        launch()
        ti.sync()
        rates = []
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(args.steps):
                launch()
            ti.sync()
            rates.append(s.shape[0] * s.shape[1] * args.steps / (time.perf_counter() - t) / 1e6)
        return statistics.median(rates)

    full = rate(lambda: lat.step(0, False))
    ny, nx = s.shape
    print(f"{args.workload} {nx}x{ny}: whole step {full:.1f} MLUPS ({1e3 / full:.1f} ns per node)")
    for name, launch in (("moments", moments_only), ("collision", collision_only), ("bounce-back", bounce_back_only)):
        r = rate(launch)
        print(
            f"  {name:12s} {r:8.1f} MLUPS-equivalent, {1e3 / r:5.1f} ns per node, {full / r * 100:3.0f} % of the step"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

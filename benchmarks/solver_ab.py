"""The solver step of another checkout against this one, interleaved in one process.

    python -m benchmarks.solver_ab --other /path/to/other/checkout [--repeats 9] [--steps 200] [--warm 0] [--json]

For kernel changes: both solvers are built on each ``benchmarks.lbm``
workload from the same initial state and stepped in alternation (200 steps
each, the order swapped every repeat), in one process with the same Taichi
threads, so the machine's drift cancels out of the back-to-back ratios.
After the runs the two population sets are compared: a restructuring that
keeps every float operation gives ``identical: true``.

``--warm N`` starts both from the state this checkout's solver reaches
after N steps (populations copied into both) instead of the initial one:
a change whose gain hangs on the state of the flow (how much of it is
bulk, how far the colours have spread) is timed where a long run spends
most of its steps. The default runs take 30000-40000 steps; a red-free
skip that ran 1.25x here from the initial state ran 0.93x from step
18000 (BENCHMARKS.md, sixth round).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import pathlib
import statistics
import sys
import time

from lbtrack.cli_parser import non_negative_int

from .lbm import WORKLOADS


def _load_other_lbm(checkout: pathlib.Path):
    """The other checkout's ``lbm`` package, imported as ``lbm_other`` beside this one's."""
    init = checkout / "lbm" / "__init__.py"
    if not init.exists():
        raise ValueError(f"{checkout}: no lbm/ package there")
    spec = importlib.util.spec_from_file_location("lbm_other", init, submodule_search_locations=[str(init.parent)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["lbm_other"] = module
    spec.loader.exec_module(module)
    return module


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.solver_ab", description=__doc__.split("\n\n")[0])
    ap.add_argument("--other", required=True, help="checkout whose solver to compare (its lbm/ folder)")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument(
        "--warm", type=non_negative_int, default=0, help="start both from this checkout's state after N steps"
    )
    ap.add_argument("--workloads", nargs="+", choices=WORKLOADS, default=list(WORKLOADS))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import numpy as np
    import taichi as ti

    import lbm.parameters
    import lbm.solver
    from lbm import backend

    from .lbm import build

    backend.init("cpu")
    try:
        _load_other_lbm(pathlib.Path(args.other))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    other_backend = importlib.import_module("lbm_other.backend")
    other_backend._state.update(backend._state)  # one Taichi runtime for both
    other_solver = importlib.import_module("lbm_other.solver")
    other_solver.FluidParameters = lbm.parameters.FluidParameters  # accept this checkout's parameters
    this_class = lbm.solver.ColorGradientSolver
    results = []
    for workload in args.workloads:
        this, phi = build(workload, "cpu")
        lbm.solver.ColorGradientSolver = other_solver.ColorGradientSolver  # build() imports it by name
        try:
            other, _ = build(workload, "cpu")
        finally:
            lbm.solver.ColorGradientSolver = this_class
        if this.kernel != other.kernel:  # a native build that failed falls back to Taichi: no comparison
            print(
                f"error: {workload}: this checkout steps with the {this.kernel} kernel, the other with "
                f"{other.kernel} (a native build failed? see lbm.native_build.last_error)",
                file=sys.stderr,
            )
            return 2
        for s in (other, this):
            s.set_state(phi)
        if args.warm > 0:  # both from the state this checkout's solver reaches
            this.step(args.warm)
            state = (*this.populations(), *this.velocity, this.step_count)
            for s in (other, this):
                s._load_populations(*state)
        for s in (other, this):
            s.step(20)
        ti.sync()
        updates = this.shape[0] * this.shape[1] * args.steps
        rates = {"this": [], "other": []}
        ratios = []
        for r in range(args.repeats):
            order = (("other", other), ("this", this)) if r % 2 == 0 else (("this", this), ("other", other))
            for name, s in order:
                t = time.perf_counter()
                s.step(args.steps)
                ti.sync()
                rates[name].append(updates / (time.perf_counter() - t) / 1e6)
            ratios.append(rates["this"][-1] / rates["other"][-1])
        identical = all(np.array_equal(a, b) for a, b in zip(this.populations(), other.populations()))
        row = {
            "workload": workload,
            "shape": [this.shape[1], this.shape[0]],
            "this_mlups": round(statistics.median(rates["this"]), 2),
            "other_mlups": round(statistics.median(rates["other"]), 2),
            "ratio": round(statistics.median(ratios), 3),
            "ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],
            "steps": this.step_count,
            "warm": args.warm,
            "identical": identical,
            "kernel": this.kernel,
        }
        results.append(row)
        print(
            f"{workload:8s} ({this.kernel}) this {row['this_mlups']:.1f} MLUPS, other {row['other_mlups']:.1f} MLUPS, "
            f"this/other {row['ratio']:.3f} ({row['ratio_range'][0]:.2f}-{row['ratio_range'][1]:.2f}); "
            f"populations after {row['steps']} steps {'identical' if identical else 'DIFFER'}"
        )
    if args.json:
        print(json.dumps({"results": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The inlet's dispersed mass over issue 36's grid of inlet widths and speeds.

    python -m benchmarks.inlet [--steps 2000]

A 40-row channel between walls, two layouts: ``jet``, the whole first
column a velocity inlet with a Poiseuille profile of peak ``u_max``, its
middle ``width`` share of rows dispersed (phi = +1), the rest continuous;
``nozzle``, the inlet on the middle ``width`` share of the first column
only, walled above and below, all of it dispersed, its own Poiseuille
profile across its rows. The channel is long enough that nothing
dispersed reaches the outlet in ``steps``. The
figure is the dispersed mass gained in the fluid nodes over the prescribed
sum of (1 + phi) / 2 u_x over the inlet nodes and steps, minus 1.
"""

from __future__ import annotations

import argparse

import numpy as np

WIDTHS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
SPEEDS = (0.01, 0.02, 0.03, 0.04, 0.05)


LAYOUTS = ("jet", "nozzle")


def dispersed_delivery(width: float, u_max: float, steps: int = 2000, layout: str = "jet") -> float:
    """Dispersed mass gained / prescribed - 1 (module docstring)."""
    from lbm.parameters import FluidParameters
    from lbm.solver import ColorGradientSolver

    ny, rows_fluid = 42, 40
    nx = int(u_max * steps * 1.5) + 40
    solid = np.zeros((ny, nx), bool)
    solid[0] = solid[-1] = True
    inlet, outlet = np.zeros((ny, nx), bool), np.zeros((ny, nx), bool)
    outlet[1:-1, -1] = True
    rows = max(1, round(width * rows_fluid))
    first = 1 + (rows_fluid - rows) // 2
    phi_in = -np.ones((ny, nx))
    phi_in[first : first + rows, 0] = 1.0
    if layout == "jet":
        inlet[1:-1, 0] = True
        y, span = np.arange(ny) - 0.5, rows_fluid  # walls half-way between rows 0 and 1, ny - 2 and ny - 1
    else:
        inlet[first : first + rows, 0] = True
        solid[1:-1, 0] = ~inlet[1:-1, 0]
        y, span = np.arange(ny) - (first - 0.5), rows
    u = np.repeat(np.clip(4 * u_max * y * (span - y) / span**2, 0, None)[:, None], nx, 1)
    s = ColorGradientSolver(
        (ny, nx),
        FluidParameters(A=0.04, beta=0.7),
        solid=solid,
        inlet={"mask": inlet, "ux": u, "phi": phi_in},
        outlet=outlet,
    )
    s.set_state(-1.0)
    m0 = s.colour_masses()[0]
    s.step(steps)
    prescribed = steps * ((1 + phi_in) / 2 * u)[inlet].sum()
    return (s.colour_masses()[0] - m0) / prescribed - 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.inlet", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=2000)
    args = p.parse_args(argv)
    print("| layout | share of the width | " + " | ".join(f"u_max {u}" for u in SPEEDS) + " |")
    print("|---" * (len(SPEEDS) + 2) + "|")
    worst = 0.0
    for layout in LAYOUTS:
        for w in WIDTHS:
            errs = [dispersed_delivery(w, u, args.steps, layout) for u in SPEEDS]
            worst = max(worst, max(map(abs, errs)))
            print(f"| {layout} | {w:.0%} | " + " | ".join(f"{e:+.1e}" for e in errs) + " |", flush=True)
    print(f"largest |gained / prescribed - 1|: {worst:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

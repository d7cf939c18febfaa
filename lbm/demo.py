"""Two droplets pressed together, with and without near-contact repulsion.

The near-contact repulsion at a glance (``python -m lbm demo``): each
droplet's dispersed phase is pushed toward the other by a body force; without
repulsion the film drains and they coalesce, with it they stay two droplets
separated by a thin film. Writes ``two_droplets.png`` (phase field
snapshots) into the output folder.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np
from scipy import ndimage
from tqdm import tqdm

from .parameters import FluidParameters
from .phase_field import interface_phi
from .solver import ColorGradientSolver

SHAPE = (80, 160)  # ny, nx (lu)
RADIUS = 16.0  # lu
PUSH = 2e-5  # body force density on the dispersed phase (lattice units)


def initial_phase(shape=SHAPE, radius=RADIUS, gap=8.0, width=2.0):
    """Two tanh disks of radius ``radius`` on the mid-line, ``gap`` lu apart (lu)."""
    ny, nx = shape
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    phi = -np.ones(shape)
    for cx in (nx / 2 - radius - gap / 2, nx / 2 + radius + gap / 2):
        phi = np.maximum(phi, interface_phi(np.hypot(x - cx, y - ny / 2) - radius, width))
    return phi


def run(A_h: float, steps: int, snapshots: int, arch: str, progress: tqdm | None = None):
    """Return (solver, list of (step, phi)) for one pressing run."""
    s = ColorGradientSolver(SHAPE, FluidParameters(A=0.01, beta=0.7, A_h=A_h, h_min=3), arch=arch)
    s.set_state(initial_phase())
    x = np.arange(SHAPE[1])[None, :]
    frames = [(0, s.phi)]
    chunk = 100
    every = max(chunk, (steps // snapshots) // chunk * chunk)
    for k in range(steps // chunk):
        phi = s.phi
        push = np.where(x < SHAPE[1] // 2, PUSH, -PUSH) * (1 + phi) / 2
        s.set_force_field(push, np.zeros_like(push))
        s.step(chunk)
        if progress is not None:
            progress.update(chunk)
        if (k + 1) * chunk % every == 0:
            frames.append((s.step_count, s.phi))
    return s, frames


def main(out: str, steps: int = 5000, arch: str = "cpu") -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = pathlib.Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    snapshots = 4
    t0 = time.perf_counter()
    results = {}
    with tqdm(total=2 * steps, desc="two droplets", unit="step") as bar:
        for A_h in (0.0, 0.02):
            solver, frames = run(A_h, steps, snapshots, arch, bar)
            results[A_h] = frames
    wall = time.perf_counter() - t0
    fig, axes = plt.subplots(2, len(results[0.0]), figsize=(3.2 * len(results[0.0]), 3.6), squeeze=False)
    for row, (A_h, frames) in enumerate(results.items()):
        for col, (step, phi) in enumerate(frames):
            ax = axes[row, col]
            ax.imshow(phi, cmap="gray", vmin=-1, vmax=1)
            n = ndimage.label(phi > 0)[1]
            ax.set_title(f"A_h={A_h:g}  step {step}  ({n} drop{'s' if n != 1 else ''})", fontsize=8)
            ax.axis("off")
    fig.suptitle(f"Two droplets pressed together (80x160 lattice, {solver.arch}, {wall:.0f} s)", fontsize=10)
    fig.tight_layout()
    path = out_dir / "two_droplets.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    final = {A_h: ndimage.label(frames[-1][1] > 0)[1] for A_h, frames in results.items()}
    print(
        f"arch: {solver.arch}; without repulsion: {final[0.0]} droplet(s), "
        f"with repulsion: {final[0.02]} droplet(s); wrote {path}"
    )
    return path

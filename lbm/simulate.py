"""Run a scenario into a frames file, with progress, clean Ctrl-C and resume.

The run advances in chunks of ``scenario.inlet_switch_period()`` steps
(updating the inlet's phase between chunks). Every ``steps_per_frame``
steps it renders a frame, labels the droplets and appends both to the file.
The solver state and the identity tracker are checkpointed into
``/checkpoint`` every ``checkpoint_every`` frames and when the run is
interrupted (SIGINT/Ctrl-C is turned into a stop request honoured between
chunks, so the file and checkpoint are always consistent). ``resume=True``
drops the frames written after the checkpoint and continues from it; the
result is identical to an uninterrupted run on the same arch.
"""

from __future__ import annotations

import contextlib
import json
import pathlib
import signal
import time

import h5py
import numpy as np
from tqdm import tqdm

from .checkpoint import load_checkpoint, save_checkpoint
from .droplets import label_droplets
from .framefile import FramesWriter
from .identity import IdentityTracker
from .render import render_frame
from .solver import ColorGradientSolver


@contextlib.contextmanager
def _stop_on_sigint():
    flag = {"stop": False}

    def handler(signum, frame):
        if flag["stop"]:
            raise KeyboardInterrupt  # second Ctrl-C: give up at once
        flag["stop"] = True

    try:
        old = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not in the main thread
        yield flag
        return
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old)


def _save_tracker(h5, tracker):
    st = tracker.state()
    g = h5["checkpoint"]
    for k in ("tracker_labels", "tracker_ids"):
        if k in g:
            del g[k]
    if st["labels"] is not None:
        g.create_dataset("tracker_labels", data=st["labels"], compression="gzip", compression_opts=1)
    g.create_dataset("tracker_ids", data=st["ids"])
    g.attrs["tracker_next_id"] = st["next_id"]


def _load_tracker(h5):
    g = h5["checkpoint"]
    t = IdentityTracker()
    t.restore(
        {
            "next_id": g.attrs["tracker_next_id"],
            "labels": g["tracker_labels"][()] if "tracker_labels" in g else None,
            "ids": g["tracker_ids"][()],
        }
    )
    return t


def simulate(
    scenario, out_dir, arch="cpu", resume=False, save_phase=False, checkpoint_every=10, progress=True, max_frames=None
):
    """Simulate ``scenario`` into ``out_dir/frames.h5``; return a summary dict.

    ``max_frames`` stops early after that many frames in this call (for tests
    of interruption and resume).
    """
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "frames.h5"
    solid = scenario.solid()
    spf = scenario.steps_per_frame
    chunk = scenario.inlet_switch_period()
    if resume:
        if not path.exists():
            raise ValueError(f"{path}: nothing to resume")
        with h5py.File(path, "r") as h5:
            if "checkpoint" not in h5:
                raise ValueError(f"{path}: no checkpoint to resume from")
            if h5.attrs.get("scenario") != scenario.name:
                raise ValueError(f"{path} holds scenario {h5.attrs.get('scenario')!r}, not {scenario.name!r}")
            tracker = _load_tracker(h5)
            n_done = int(h5["checkpoint"].attrs["frames_done"])
        solver = load_checkpoint(path, arch=arch)
        writer = FramesWriter(path, mode="a")
        writer.truncate(n_done)
    else:
        inlet, outlet = scenario.boundaries()
        ux, uy = scenario.inlet_velocity()
        solver = ColorGradientSolver(
            scenario.shape,
            scenario.params(),
            solid=solid,
            outlet=outlet,
            inlet={"mask": inlet, "ux": ux, "uy": uy, "phi": scenario.inlet_phi(0)},
            arch=arch,
        )
        solver.set_state(scenario.initial_phase())
        tracker = IdentityTracker()
        attrs = {
            "scenario": scenario.name,
            "scenario_config": json.dumps(scenario.description()),
            "parameters": solver.params.to_json(),
            "steps_per_frame": spf,
            "arch": solver.arch,
            "surface_tension": solver.params.surface_tension,
            "pixel_mapping": "continuous 20, dispersed 230, linear in phi; walls 110",
        }
        writer = FramesWriter(path, scenario.shape, solid, attrs, save_phase=save_phase)
        n_done = 0

    def write_frame():
        phi = solver.phi
        labels, table = label_droplets(phi, solid)
        events = tracker.update(writer.n_frames, labels, table)
        writer.append(
            render_frame(phi, solid),
            solver.step_count,
            table,
            events,
            phase=phi.astype(np.float16) if "phase" in writer.h5 else None,
        )

    def checkpoint():
        save_checkpoint(solver, writer.h5)
        writer.h5["checkpoint"].attrs["frames_done"] = writer.n_frames
        _save_tracker(writer.h5, tracker)
        writer.h5.flush()

    total_steps = (scenario.frames - 1) * spf
    interrupted = False
    t0 = time.perf_counter()
    steps0 = solver.step_count
    bar = tqdm(
        total=total_steps,
        initial=solver.step_count,
        unit="step",
        disable=not progress,
        desc=f"{scenario.name} ({solver.arch})",
        dynamic_ncols=True,
        mininterval=1.0,
    )
    try:
        with _stop_on_sigint() as flag:
            if writer.n_frames == 0:
                write_frame()
                checkpoint()
            frames_this_call = 0
            last_inlet = None
            while writer.n_frames < scenario.frames:
                if flag["stop"] or (max_frames is not None and frames_this_call >= max_frames):
                    interrupted = True
                    break
                phi_in = scenario.inlet_phi(solver.step_count)
                if not np.array_equal(phi_in, last_inlet):
                    solver.update_inlet(phi=phi_in)
                    last_inlet = phi_in
                solver.step(chunk)
                bar.update(chunk)
                if solver.step_count % spf == 0:
                    write_frame()
                    frames_this_call += 1
                    dt = time.perf_counter() - t0
                    mlups = (solver.step_count - steps0) * solid.size / dt / 1e6
                    bar.set_postfix(frames=f"{writer.n_frames}/{scenario.frames}", MLUPS=f"{mlups:.1f}")
                    if writer.n_frames % checkpoint_every == 0:
                        checkpoint()
            checkpoint()
    finally:
        bar.close()
        n_frames = writer.n_frames
        n_truth = writer.h5["truth"].shape[0]
        writer.close()
    wall = time.perf_counter() - t0
    return {
        "path": str(path),
        "frames": n_frames,
        "truth_rows": n_truth,
        "interrupted": interrupted,
        "arch": solver.arch,
        "wall_s": wall,
        "steps": solver.step_count,
        "mlups": (solver.step_count - steps0) * solid.size / max(wall, 1e-9) / 1e6,
    }

"""Run a scenario into a frames file, with progress, clean Ctrl-C and resume.

The run advances in chunks of ``scenario.inlet_switch_period()`` steps
(updating the inlet's phase between chunks). Every ``steps_per_frame``
steps it renders a frame, labels the droplets and appends both to the file.
The solver state and the identity tracker are checkpointed into
``frames.checkpoint.h5`` every ``checkpoint_every`` frames and when the run is
interrupted (SIGINT/Ctrl-C is turned into a stop request honoured between
chunks, so the file and checkpoint are always consistent). ``resume=True``
drops the frames written after the checkpoint and continues from it; the
result is identical to an uninterrupted run on the same arch.

The checkpoint is a file of its own beside the frames file
(:func:`checkpoint_path`), written whole under a temporary name, flushed to
the disk and renamed over the previous one, so a kill at any instant leaves
a complete checkpoint to resume from: the previous one or the new one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import pathlib
import signal
import time

import h5py
import numpy as np
from tqdm import tqdm

from lbtrack.resources import check_disk

from .checkpoint import CHECKPOINT_BYTES_PER_NODE, load_checkpoint, save_checkpoint
from .dispersed_velocity import binned_sums
from .droplets import label_droplets
from .framefile import FramesWriter, folder_lock, read_frames_file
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


CHECKPOINT = "checkpoint"  # the group inside the checkpoint file
# Fault injection for the tests: LBTRACK_KILL_AT=<point>:<n> SIGKILLs the process the n-th
# time a checkpoint write reaches <point> ("staged": the new checkpoint file is complete beside
# the old one; "replaced": it has just been renamed over the old one, and at the first
# checkpoint the frames file does not yet have its name).
_KILL_AT = os.environ.get("LBTRACK_KILL_AT", "")
_reached: dict = {}


def _fault_point(name: str) -> None:
    if not _KILL_AT.startswith(name + ":"):
        return
    _reached[name] = _reached.get(name, 0) + 1
    if _reached[name] == int(_KILL_AT.split(":")[1]):
        os.kill(os.getpid(), signal.SIGKILL)


def _partial(path: pathlib.Path) -> pathlib.Path:
    """Where a new frames file is written until its first checkpoint (Windows cannot rename an open file)."""
    return path if os.name == "nt" else path.with_name(path.name + ".partial")


def checkpoint_path(frames: pathlib.Path) -> pathlib.Path:
    """The checkpoint of the frames file ``frames``: ``frames.checkpoint.h5`` beside ``frames.h5``.

    A file of its own, replaced by a rename, rather than a group inside the frames file: HDF5
    rewrites a file's metadata in place, and a kill in the middle of a flush can leave the links
    of neither the old group nor the new one, where a rename (atomic on POSIX and Windows) leaves
    one of the two files.
    """
    frames = pathlib.Path(frames)
    return frames.with_name(frames.name.removesuffix(".h5") + ".checkpoint.h5")


def has_checkpoint(frames) -> bool:
    """Whether the frames file ``frames`` has a checkpoint to resume from."""
    return checkpoint_path(frames).exists()


def _write_checkpoint(path: pathlib.Path, solver, tracker, frames_done: int, rows: dict) -> None:
    """Write the checkpoint file ``path`` whole beside the old one, then rename it over it. ``rows``:
    the truth and events rows of the frames done (FramesWriter.row_counts), which a resume keeps unread."""
    staged = path.with_name(path.name + ".next")
    with h5py.File(staged, "w") as h5:  # a partial one left by a kill is overwritten
        save_checkpoint(solver, h5, group=CHECKPOINT)
        g = h5[CHECKPOINT]
        g.attrs["frames_done"] = frames_done
        for name, n in rows.items():
            g.attrs[f"{name}_rows"] = n
        _save_tracker(g, tracker)
    _durable(staged)
    _fault_point("staged")
    os.replace(staged, path)
    _durable(path.parent)
    _fault_point("replaced")


def _durable(path: pathlib.Path) -> None:
    """fsync a file or folder, so that a rename after it survives a power cut too (a kill needs no more)."""
    if os.name == "nt" and path.is_dir():
        return  # folders cannot be opened for fsync there
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _save_tracker(g, tracker):
    """The identity tracker's state into the (new) checkpoint group ``g``."""
    st = tracker.state()
    if st["labels"] is not None:
        g.create_dataset("tracker_labels", data=st["labels"], compression="gzip", compression_opts=1)
    g.create_dataset("tracker_ids", data=st["ids"])
    g.attrs["tracker_next_id"] = st["next_id"]


def _load_tracker(g):
    t = IdentityTracker()
    t.restore(
        {
            "next_id": g.attrs["tracker_next_id"],
            "labels": g["tracker_labels"][()] if "tracker_labels" in g else None,
            "ids": g["tracker_ids"][()],
        }
    )
    return t


def changed_parameters(stored: dict, scenario) -> list[str]:
    """'name: stored -> requested' for every scenario field that differs from the file's.

    A field the file does not name (added to the scenario after the file was
    written) counts as its default value.
    """
    wanted = json.loads(json.dumps(scenario.description()))
    defaults = {f.name: f.default for f in dataclasses.fields(scenario) if f.default is not dataclasses.MISSING}
    stored = json.loads(json.dumps({k: v for k, v in defaults.items() if k in wanted})) | stored
    return [
        f"{k}: {stored.get(k)!r} -> {wanted.get(k)!r}"
        for k in sorted(set(stored) | set(wanted))
        if stored.get(k) != wanted.get(k)
    ]


def simulate(
    scenario,
    out_dir,
    arch="cpu",
    resume=False,
    save_phase=False,
    checkpoint_every=10,
    progress=True,
    max_frames=None,
    overwrite=False,
):
    """Simulate ``scenario`` into ``out_dir/frames.h5``; return a summary dict.

    The folder is locked for the whole run (``lbm.framefile.folder_lock``):
    a second simulation of it is refused before anything is touched. An
    existing frames file is refused unless ``resume`` (continue it; the
    scenario must be the one it was simulated with) or ``overwrite``.
    ``max_frames`` stops early after that many frames in this call (for tests
    of interruption and resume).
    """
    scenario.params()  # refuse a scenario that cannot run before anything is written
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with folder_lock(out_dir):
        return _simulate(scenario, out_dir, arch, resume, save_phase, checkpoint_every, progress, max_frames, overwrite)


def _simulate(scenario, out_dir, arch, resume, save_phase, checkpoint_every, progress, max_frames, overwrite):
    path = out_dir / "frames.h5"
    # room for one more frame and two checkpoints (the new one is staged beside the old): checked
    # before the run and before every write, so a full disk stops the run between writes, with the
    # last complete checkpoint in place, instead of in the middle of one
    ny, nx = scenario.shape
    room = 2 * ny * nx * CHECKPOINT_BYTES_PER_NODE + ny * nx * (3 if save_phase else 1)
    check_disk(out_dir, room, "the simulation")
    solid = scenario.solid()
    spf = scenario.steps_per_frame
    chunk = scenario.inlet_switch_period()
    if not resume and path.exists():
        if not overwrite:
            raise ValueError(f"{path} exists: resume it, or simulate into another folder")
        path.unlink()
    checkpoint_file = checkpoint_path(path)
    if resume:
        if not path.exists():
            before = " (it was stopped before its first checkpoint: simulate again)" if _partial(path).exists() else ""
            raise ValueError(f"{path}: nothing to resume{before}")
        if not checkpoint_file.exists():
            raise ValueError(f"{path}: no checkpoint to resume from ({checkpoint_file.name} is missing)")
        with read_frames_file(path, complete=False) as h5:  # its last frame may be declared, unwritten
            if h5.attrs.get("scenario") != scenario.name:
                raise ValueError(f"{path} holds scenario {h5.attrs.get('scenario')!r}, not {scenario.name!r}")
            changed = changed_parameters(json.loads(h5.attrs.get("scenario_config", "{}")), scenario)
            if changed:
                raise ValueError(
                    f"{path} was simulated with other parameters ({'; '.join(changed)}): "
                    "resume with the same ones, or simulate into another folder"
                )
            stored = h5["frames"].shape[0]
        with h5py.File(checkpoint_file, "r") as ck:
            g = ck[CHECKPOINT]
            tracker = _load_tracker(g)
            n_done = int(g.attrs["frames_done"])
            rows = {k: int(g.attrs[f"{k}_rows"]) for k in ("truth", "events")}
        if n_done > stored:
            raise ValueError(f"{checkpoint_file} covers {n_done} frames, {path} holds {stored}: not its checkpoint")
        solver = load_checkpoint(checkpoint_file, group=CHECKPOINT, arch=arch)
        writer = FramesWriter(path, mode="a")
        writer.truncate(n_done, rows)
        before = writer.h5.attrs.get("kernel")
        if before is not None and not str(before).endswith(solver.kernel):  # a resume on another kernel says so
            writer.h5.attrs["kernel"] = f"{before} to frame {n_done}, then {solver.kernel}"
    else:
        checkpoint_file.unlink(missing_ok=True)  # a stale one, from a run stopped before its frames file was named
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
            "kernel": solver.kernel,
            "surface_tension": solver.params.surface_tension,
            "pixel_mapping": "continuous 20, dispersed 230, linear in phi; walls 110",
        }
        # born under a temporary name, renamed once its first checkpoint is in: a frames.h5
        # always has a checkpoint to resume from
        writer = FramesWriter(_partial(path), scenario.shape, solid, attrs, save_phase=save_phase)
        n_done = 0
    n_resumed = n_done

    def write_frame():
        check_disk(out_dir, room, f"the simulation (stopped at frame {writer.n_frames}; free space, then resume)")
        phi = solver.phi
        labels, table = label_droplets(phi, solid)
        events = tracker.update(writer.n_frames, labels, table)
        writer.append(
            render_frame(phi, solid),
            solver.step_count,
            table,
            events,
            phase=phi.astype(np.float16) if "phase" in writer.h5 else None,
            velocity=binned_sums(labels, table, *solver.velocity) if "velocity" in writer.h5 else None,
        )

    def checkpoint():
        os.fsync(writer.h5.id.get_vfd_handle())  # the frames it covers are on the disk before it is
        _write_checkpoint(checkpoint_file, solver, tracker, writer.n_frames, writer.row_counts())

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
                if _partial(path) != path:
                    os.replace(_partial(path), path)  # the open file keeps working under its new name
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
        "resumed_at_frame": n_resumed,
        "arch": solver.arch,
        "kernel": solver.kernel,
        "wall_s": wall,
        "steps": solver.step_count,
        "mlups": (solver.step_count - steps0) * solid.size / max(wall, 1e-9) / 1e6,
    }

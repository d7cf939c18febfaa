"""The frames file (HDF5): rendered frames, the solid mask, time and exact ground truth.

Layout (``../shared/DESIGN.md``)::

    /frames   uint8 (T, ny, nx)   rendered density images (lbm.render)
    /phase    float16 (T, ny, nx) phase field (optional)
    /solid    bool (ny, nx)
    /time     int64 (T,)          lattice step of each frame
    /truth    TRUTH_DTYPE rows    one per droplet per frame (lbm.droplets)
    /events   EVENT_DTYPE rows    birth / exit / breakup / merge (lbm.identity)
    attrs     scenario, parameters (JSON), steps_per_frame, arch, version, git revision

The latest solver state for ``--resume`` is a file of its own beside it,
``frames.checkpoint.h5`` (lbm.simulate.checkpoint_path).

Frames are appended one at a time and flushed, chunked per frame and
gzip-compressed, so an interrupted file stays readable. The truth and
events rows are not compressed: appending to a compressed chunk rewrites
the whole chunk, rows already written included, and a kill in the middle
of that write left a chunk that no longer decompresses (the checkpointed
rows lost with it); an uncompressed chunk takes the new rows' bytes only.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import subprocess

import h5py
import numpy as np

from lbtrack import __version__
from lbtrack.resources import check_memory

from .dispersed_velocity import BIN_PX, grid_shape
from .droplets import TRUTH_DTYPE
from .identity import EVENT_DTYPE


def git_revision() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=pathlib.Path(__file__).parent,
            timeout=5,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class FramesWriter:
    """Append frames and ground truth to a new or existing frames file."""

    def __init__(self, path, shape=None, solid=None, attrs=None, save_phase=False, mode="w"):
        self.path = pathlib.Path(path)
        self.h5 = h5py.File(self.path, mode)
        if mode == "w":
            ny, nx = shape
            h = self.h5
            h.create_dataset(
                "frames",
                (0, ny, nx),
                np.uint8,
                maxshape=(None, ny, nx),
                chunks=(1, ny, nx),
                compression="gzip",
                compression_opts=4,
            )
            if save_phase:
                h.create_dataset(
                    "phase",
                    (0, ny, nx),
                    np.float16,
                    maxshape=(None, ny, nx),
                    chunks=(1, ny, nx),
                    compression="gzip",
                    compression_opts=4,
                )
            rows, cols = grid_shape((ny, nx))
            velocity = h.create_dataset(
                "velocity", (0, 3, rows, cols), np.float32, maxshape=(None, 3, rows, cols), chunks=(16, 3, rows, cols)
            )
            velocity.attrs["bin_px"] = BIN_PX
            velocity.attrs["layout"] = "per frame: node count, sum ux, sum uy (lu/ts) of uncut droplets' nodes per bin"
            h.create_dataset("solid", data=np.asarray(solid, bool), compression="gzip")
            h.create_dataset("time", (0,), np.int64, maxshape=(None,), chunks=(1024,))
            h.create_dataset("truth", (0,), TRUTH_DTYPE, maxshape=(None,), chunks=(4096,))
            h.create_dataset("events", (0,), EVENT_DTYPE, maxshape=(None,), chunks=(1024,))
            attrs = dict(attrs or {})
            attrs.setdefault("version", __version__)
            attrs.setdefault("git_revision", git_revision())
            for k, v in attrs.items():
                h.attrs[k] = v if isinstance(v, (str, int, float, np.integer, np.floating)) else json.dumps(v)
            h.flush()

    @property
    def n_frames(self) -> int:
        return int(self.h5["frames"].shape[0])

    def append(self, frame: np.ndarray, step: int, truth: np.ndarray, events: np.ndarray, phase=None, velocity=None):
        """One frame, its step, its truth and events rows, and where the file keeps them its phase field and
        binned velocity sums (lbm.dispersed_velocity)."""
        h = self.h5
        t = self.n_frames
        for name, value in (("frames", frame), ("phase", phase), ("velocity", velocity)):
            if name in h and value is not None:
                h[name].resize(t + 1, axis=0)
                h[name][t] = value
        h["time"].resize(t + 1, axis=0)
        h["time"][t] = step
        for name, rows in (("truth", truth), ("events", events)):
            if len(rows):
                n = h[name].shape[0]
                h[name].resize(n + len(rows), axis=0)
                h[name][n:] = rows
        h.flush()

    def row_counts(self) -> dict:
        """Rows of truth and events written so far (a checkpoint keeps them, for ``truncate``)."""
        return {name: int(self.h5[name].shape[0]) for name in ("truth", "events")}

    def truncate(self, n_frames: int, rows: dict) -> None:
        """Drop frames (and their truth and events) from index n_frames on (for --resume).

        ``rows``: the truth and events row counts of the first n_frames frames (``row_counts`` at the
        checkpoint); the rows after them are dropped unread, since a kill may have left them half
        written.
        """
        h = self.h5
        for name in ("frames", "phase", "velocity", "time"):
            if name in h:
                h[name].resize(n_frames, axis=0)
        for name in ("truth", "events"):
            h[name].resize(rows[name], axis=0)
        h.flush()

    def close(self):
        self.h5.close()


@contextlib.contextmanager
def folder_lock(out_dir):
    """Hold ``out_dir/frames.h5.lock`` for a whole simulation (an advisory OS lock).

    A second simulation of the same folder is refused, with ValueError,
    before it opens, truncates or deletes anything; the lock goes with the
    process, so a killed run leaves no stale lock behind.
    """
    path = pathlib.Path(out_dir) / "frames.h5.lock"
    fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        lock_exclusive(fd)
    except OSError:
        os.close(fd)
        raise ValueError(f"{out_dir}: another simulation is writing this folder ({path.name} is held)") from None
    try:
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def lock_exclusive(fd: int) -> None:
    """Non-blocking exclusive lock of an open file; OSError if another process holds it."""
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    else:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)


def read_frames_file(path, complete: bool = True):
    """Open a frames file for reading; raises ValueError with one clear line if it is not one.

    ``complete=False`` (a file to resume): frames the file declares but does not store are
    accepted, since a kill between growing /frames and writing the frame leaves one; the resume
    drops every frame after its checkpoint, unread.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    try:
        h5 = h5py.File(path, "r")
    except BlockingIOError:
        raise ValueError(f"{path}: locked by another process (is a simulation still writing it?)") from None
    except OSError:
        raise ValueError(f"{path}: not an HDF5 file") from None
    if "frames" not in h5:
        h5.close()
        raise ValueError(f"{path}: HDF5 file without /frames (not a frames file)")
    try:
        _check_frames(path, h5["frames"], complete)
    except ValueError:
        h5.close()
        raise
    return h5


#: the largest frame a frames file may hold (px): 8192 x 8192
MAX_FRAME_PIXELS = 1 << 26
#: the fields of /truth every reader needs
TRUTH_FIELDS = ("frame", "droplet_id", "cx", "cy", "x", "y", "w", "h")


def _check_frames(path, frames, complete: bool = True) -> None:
    """Sizes declared by a file are checked against what it stores before anyone allocates them
    (``complete=False``: the frame size only)."""
    if frames.ndim != 3:
        raise ValueError(f"{path}: /frames has shape {frames.shape}, expected (T, ny, nx)")
    t, ny, nx = frames.shape
    if frames.dtype not in (np.uint8, np.uint16) and frames.dtype.kind != "f":
        raise ValueError(f"{path}: /frames are {frames.dtype}; expected uint8, uint16 or floats in [0, 1]")
    if ny * nx > MAX_FRAME_PIXELS:
        raise ValueError(f"{path}: frames of {nx} x {ny} px; at most {MAX_FRAME_PIXELS} px per frame are supported")
    if t == 0 or not complete:
        return
    if frames.dtype.kind == "f":  # float frames must lie in [0, 1]: the first one says whether they do
        first = frames[0]
        if not (np.all(np.isfinite(first)) and first.min() >= 0 and first.max() <= 1):
            raise ValueError(
                f"{path}: /frames are {frames.dtype} with values {first.min():g} to {first.max():g} in frame 0; "
                "float frames must lie in [0, 1]"
            )
    if frames.chunks is None:
        stored = frames.id.get_storage_size() >= frames.size * frames.dtype.itemsize
    else:
        expected = np.prod([-(-n // c) for n, c in zip(frames.shape, frames.chunks)])
        stored = frames.id.get_num_chunks() >= expected
    if not stored:
        raise ValueError(f"{path}: /frames declares {t} frames of {nx} x {ny} px but does not store them")


def read_truth(h5) -> np.ndarray:
    """The /truth table of an open frames file, checked: ValueError naming the first problem.

    It must have the fields ``TRUTH_FIELDS``, frame numbers within the file's
    frames and finite boxes and centroids.
    """
    name = h5.filename
    if "truth" not in h5:
        raise ValueError(f"{name}: no /truth table (no ground truth in this file)")
    ds = h5["truth"]
    missing = [f for f in TRUTH_FIELDS if f not in (ds.dtype.names or ())]
    if missing:
        raise ValueError(f"{name}: /truth lacks the field(s) {', '.join(missing)}")
    check_memory(ds.shape[0] * ds.dtype.itemsize, f"{name}'s /truth table of {ds.shape[0]} rows")
    truth = ds[()]
    n = h5["frames"].shape[0]
    frame = truth["frame"]
    out = np.flatnonzero((frame < 0) | (frame >= n))
    if len(out):
        raise ValueError(f"{name}: /truth row {out[0]} is in frame {frame[out[0]]}, outside the file's 0..{n - 1}")
    for f in TRUTH_FIELDS[2:]:
        bad = np.flatnonzero(~np.isfinite(truth[f]))
        if len(bad):
            raise ValueError(f"{name}: /truth row {bad[0]} has {f} = {truth[f][bad[0]]}")
    return truth

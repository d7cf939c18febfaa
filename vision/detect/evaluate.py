"""AP@0.5 of the detector, Darknet's ``detector map`` way.

    python -m vision.evaluate                      # shipped weights, 200 fresh synthetic images (seed 999)
    python -m vision.evaluate --data DIR           # a Darknet-layout dataset's valid.txt
    python -m vision.evaluate --frames frames.h5   # a frames file against its /truth boxes
    ... --json                                      # last line: {"ap50": ...}

A frames file is read through its HDF5 contract (/frames, /truth), so any
file with that layout works, not only the solver's.
"""

from __future__ import annotations

import json
import sys

import numpy as np
from tqdm import tqdm

from lbtrack.cli_parser import CommandParser, one_line_errors, positive_int
from lbtrack.resources import check_memory

from ..conventions import as_grey, from_yolo_labels
from ..options import add_arch_option, add_backend_option, torch_device
from ..weights import WeightsError
from .average_precision import average_precision
from .dataset import read_split
from .detector import DEFAULT_CFG, DEFAULT_WEIGHTS, Detector
from .synthetic import make_image


def synthetic_set(n=200, seed=999, recipe="emulsion"):
    images, truths = [], []
    for k in range(n):
        img, boxes = make_image(recipe, np.random.default_rng([seed, k]))
        images.append(img)
        truths.append(boxes)
    return images, truths


def frames_set(path, max_frames=None):
    import h5py

    try:
        h5 = h5py.File(path, "r")
    except OSError:
        raise ValueError(f"{path}: not a readable HDF5 file") from None
    with h5:
        if "frames" not in h5 or "truth" not in h5:
            raise ValueError(f"{path}: needs /frames and /truth (a frames file with ground truth)")
        if h5["frames"].ndim != 3:
            raise ValueError(f"{path}: /frames has shape {h5['frames'].shape}, expected (T, ny, nx)")
        t, ny, nx = h5["frames"].shape
        n = t if max_frames is None else min(max_frames, t)
        # every frame is held in memory, with the detector's padded float copy of a batch
        check_memory(n * ny * nx + 8 * 3 * 4 * ny * nx * 2, f"{n} frames of {nx} x {ny} px")
        frames = []
        for k in range(n):  # checked as they are read: a bad frame is refused before any detection
            try:
                frames.append(as_grey(h5["frames"][k]))
            except ValueError as exc:
                raise ValueError(f"{path}: frame {k}: {exc}") from None
        truth = h5["truth"][()]
    boxes = [np.stack([truth["x"], truth["y"], truth["w"], truth["h"]], 1)[truth["frame"] == k] for k in range(n)]
    return frames, boxes


def evaluate(detector, images, truths, progress=True) -> float:
    dets = []
    step = detector.batch
    for k in tqdm(range(0, len(images), step), desc="detect", disable=not progress, mininterval=1.0):
        dets += detector(images[k : k + step])
    return average_precision(dets, truths)


@one_line_errors
def main(argv=None):
    ap = CommandParser(prog="python -m vision.evaluate", description=__doc__.split("\n\n")[0])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--data", help="Darknet-layout dataset folder (uses valid.txt)")
    src.add_argument("--frames", help="frames.h5 with /truth")
    ap.add_argument("--n", type=positive_int, default=200, help="synthetic images when neither --data nor --frames")
    ap.add_argument("--cfg", default=str(DEFAULT_CFG))
    ap.add_argument("--weights", default=str(DEFAULT_WEIGHTS))
    add_backend_option(ap, default="torch")
    add_arch_option(ap)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    try:
        det = Detector(a.cfg, a.weights, backend=a.backend, device=torch_device(a.arch), conf_threshold=0.005)
        if a.frames:
            images, truths = frames_set(a.frames)
        elif a.data:
            images, norm = read_split(a.data, "valid")
            truths = [from_yolo_labels(b, img.shape) for b, img in zip(norm, images)]
        else:
            images, truths = synthetic_set(a.n)
    except (ValueError, WeightsError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    ap50 = evaluate(det, images, truths)
    print(f"AP@0.5 = {ap50:.4f} on {len(images)} images ({sum(len(t) for t in truths)} droplets)")
    if a.json:
        print(json.dumps({"ap50": ap50}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

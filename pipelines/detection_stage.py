"""Detection stage: the YOLOv3-tiny detector over every frame of a source, timed.

detections.csv rows: frame (0-based), x, y, w, h (px, top-left box), confidence.
"""

from __future__ import annotations

import csv
import itertools
import time

import numpy as np
from tqdm import tqdm


def detect_all(detector, source, progress=True, desc="detect") -> tuple[list[np.ndarray], float]:
    """(per-frame (N, 5) arrays of x, y, w, h, score; seconds spent in the detector alone)."""
    out, seconds = [], 0.0
    frames = iter(source)
    with tqdm(total=len(source) or None, desc=desc, unit="frame", disable=not progress, mininterval=1.0) as bar:
        while True:
            batch = list(itertools.islice(frames, detector.batch))
            if not batch:
                break
            t0 = time.perf_counter()
            out += detector(batch)
            seconds += time.perf_counter() - t0
            bar.update(len(batch))
    return out, seconds


def write_detections(path, detections) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "x", "y", "w", "h", "confidence"])
        for k, d in enumerate(detections):
            for x, y, bw, bh, s in d:
                w.writerow([k, f"{x:.2f}", f"{y:.2f}", f"{bw:.2f}", f"{bh:.2f}", f"{s:.4f}"])

"""Write tracker output as MOTChallenge text and as a trackpy-style CSV.

Rows are (frame, track_id, x, y, w, h, conf[, cx, cy]) with 0-based frames,
(x, y, w, h) top-left boxes in px and optionally the droplet's measured
centroid (cx, cy) px; the MOT file is 1-based (frame,id,x,y,w,h,conf,-1,-1,-1),
the CSV keeps 0-based frames and gives the centroid (the box centre when the
rows have none).
"""

from __future__ import annotations

import csv
import pathlib

import numpy as np


def write_tracks(rows, mot_path=None, csv_path=None) -> None:
    """rows: iterable of (frame, track_id, x, y, w, h, conf) or (..., conf, cx, cy)."""
    rows = sorted(rows, key=lambda r: (int(r[0]), int(r[1])))
    if mot_path is not None:
        with open(pathlib.Path(mot_path), "w") as f:
            for fr, tid, x, y, w, h, conf, *_ in rows:
                f.write(f"{int(fr) + 1},{int(tid)},{x:.2f},{y:.2f},{w:.2f},{h:.2f},{conf:.4f},-1,-1,-1\n")
    if csv_path is not None:
        with open(pathlib.Path(csv_path), "w", newline="") as f:
            wr = csv.writer(f)
            wr.writerow(["frame", "track_id", "x", "y", "w", "h", "cx", "cy"])
            for fr, tid, x, y, w, h, _, *centre in rows:
                cx, cy = centre if centre else (x + w / 2, y + h / 2)
                wr.writerow(
                    [int(fr), int(tid), f"{x:.2f}", f"{y:.2f}", f"{w:.2f}", f"{h:.2f}", f"{cx:.3f}", f"{cy:.3f}"]
                )


def read_mot(path) -> np.ndarray:
    """MOTChallenge text -> float array (N, 10); frames stay 1-based."""
    data = np.loadtxt(path, delimiter=",", ndmin=2)
    if data.size and data.shape[1] < 6:
        raise ValueError(f"{path}: not a MOTChallenge file (fewer than 6 columns)")
    return data

"""The solver's exact ground truth, read from a frames file, in the pipelines' row formats.

Rows are ``(frame, id, x, y, w, h)`` with 0-based frames and (x, y, w, h)
the bounding box of phi > 0 in px (edges on pixel borders), plus the
mass-weighted centroid (cx, cy) for the physics checks.
"""

from __future__ import annotations

import numpy as np

from lbm.flicker import settle_flicker
from lbm.framefile import read_truth as read_truth_table
from lbm.identity import EVENT_DTYPE


def read_truth(h5, settle: bool = True) -> tuple[np.ndarray, np.ndarray, dict]:
    """(truth table, events table, flicker counts) of an open frames file.

    ``settle``: break-ups and merges the labels undo within two frames are
    labelling flicker, not flow (lbm.flicker), and are undone; the counts say
    how many (all zero when ``settle`` is False).
    """
    if "truth" not in h5:
        raise ValueError(
            f"{h5.filename}: no /truth table, nothing to validate against "
            "(python -m pipelines.track detects and tracks frames without ground truth)"
        )
    truth = read_truth_table(h5)
    events = h5["events"][()] if "events" in h5 else np.zeros(0, EVENT_DTYPE)
    if not settle:
        return truth, events, {"breakups_remerged": 0, "merges_resplit": 0}
    return settle_flicker(truth, events)


def gt_rows(truth: np.ndarray) -> np.ndarray:
    """(N, 6) float rows (frame, droplet_id, x, y, w, h)."""
    return (
        np.stack([truth["frame"], truth["droplet_id"], truth["x"], truth["y"], truth["w"], truth["h"]], 1)
        .astype(float)
        .reshape(-1, 6)
    )


def write_gt(path, truth: np.ndarray) -> None:
    """MOTChallenge ground truth: frame,id,x,y,w,h,1,1,1 with 1-based frames."""
    with open(path, "w") as f:
        for fr, i, x, y, w, h in gt_rows(truth)[np.lexsort((truth["droplet_id"], truth["frame"]))]:
            f.write(f"{int(fr) + 1},{int(i)},{x:.2f},{y:.2f},{w:.2f},{h:.2f},1,1,1\n")


def per_frame_boxes(truth: np.ndarray, n_frames: int) -> list[np.ndarray]:
    """Ground-truth boxes (n, 4) of each frame."""
    rows = gt_rows(truth)
    return [rows[rows[:, 0] == k, 2:6] for k in range(n_frames)]

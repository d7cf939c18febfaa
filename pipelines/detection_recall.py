"""Where the detector misses: recall against the ground truth by droplet shape and size.

Per frame, detections are matched one-to-one to the ground-truth droplets
(Hungarian on IoU, IoU >= 0.5); the recall of each bin of aspect ratio and
of area tells which droplets the detector loses (for example the thin,
slanted droplets of a nozzle, or break-up fragments).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from vision.conventions import iou_matrix

ASPECT_BINS = (1.0, 1.3, 1.8, 3.0, np.inf)
AREA_BINS = (0.0, 150.0, 400.0, 800.0, np.inf)  # px


def detected_mask(truth: np.ndarray, detections, iou_threshold: float = 0.5) -> np.ndarray:
    """Boolean per truth row: matched by a detection of its frame at IoU >= threshold."""
    found = np.zeros(len(truth), bool)
    for f, det in enumerate(detections):
        rows = np.flatnonzero(truth["frame"] == f)
        if not len(rows) or not len(det):
            continue
        g = truth[rows]
        iou = iou_matrix(np.stack([g["x"], g["y"], g["w"], g["h"]], 1), det[:, :4])
        r, c = linear_sum_assignment(-iou)
        found[rows[r[iou[r, c] >= iou_threshold]]] = True
    return found


def _bins(values, edges, found, unit=""):
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (values >= lo) & (values < hi)
        label = f"{lo:g}-{hi:g}{unit}" if np.isfinite(hi) else f">= {lo:g}{unit}"
        out.append(
            {"bin": label, "droplets": int(sel.sum()), "recall": float(found[sel].mean()) if sel.any() else None}
        )
    return out


def recall_by_shape(truth: np.ndarray, detections) -> dict:
    """{"aspect": [...], "area": [...]} rows of bin, droplet-frames and recall."""
    found = detected_mask(truth, detections)
    return {
        "aspect": _bins(truth["aspect"].astype(float), ASPECT_BINS, found),
        "area": _bins(truth["area"].astype(float), AREA_BINS, found, " px"),
    }

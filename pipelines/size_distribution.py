"""The droplet size distribution from the tracks, beside the solver's: areas per frame and their KS distance.

A tracked droplet's area (px^2) is measured in its frame by the rule the
solver labels its truth with (vision.track.centroid.MeasuredDroplets: the
c > 1/2 pixels a core owns, the solver's phi > 0 node count) where the
row's box is a measured droplet's (IoU >= 1/2), else the box's inscribed
ellipse, pi w h / 4. Camera frames' grey levels are not the phase fraction:
``pipelines.track`` measures only the solver's frames, read by the network
in the solver's look (:func:`reads_phase_fraction`), and takes the ellipses
elsewhere.
Droplets the frame's border cuts are left out on both sides: their
visible area is not theirs. The distributions are compared by the
two-sample Kolmogorov-Smirnov distance (the largest gap between the two
empirical distribution functions, 0 to 1) over all frames.
"""

from __future__ import annotations

import numpy as np

from vision.track.centroid import MeasuredDroplets
from vision.track.iou_matching import edge_touching

from .sources import is_solver_frames


def tracked_areas(frames, rows: np.ndarray, dark=False, lineage=None) -> np.ndarray:
    """(N,) area px^2 of each track row (frame, id, x, y, w, h, ...) in its frame (module docstring).

    ``frames``: an iterable of the grey frames, in order; ``dark``: droplets darker than their surroundings;
    ``lineage``: a vision.track.region_lineage.RegionLineage fed each frame's measured droplets and the
    tracks on them in the same pass.
    """
    rows = np.asarray(rows, float).reshape(len(rows), -1) if len(rows) else np.zeros((0, 9))
    areas = np.pi * rows[:, 4] * rows[:, 5] / 4.0
    by_frame = {int(k): np.flatnonzero(rows[:, 0] == k) for k in np.unique(rows[:, 0])}
    for k, image in enumerate(frames):
        idx = by_frame.get(k, np.zeros(0, int))
        if not len(idx) and lineage is None:
            continue
        measured = MeasuredDroplets(np.asarray(image), dark=dark)
        j = measured.match(rows[idx, 2:6])
        areas[idx[j >= 0]] = measured.areas[j[j >= 0]]
        if lineage is not None:
            r = rows[idx]
            lineage.add_frame(
                k, measured, r[:, 1], r[:, 2:6], r[:, 7:9] if rows.shape[1] > 8 else r[:, 2:4] + r[:, 4:6] / 2
            )
    return areas


def reads_phase_fraction(settings: dict, source=None) -> bool:
    """Whether ``source``'s frames, read as ``settings`` say (pipelines.scaling.droplet_scale), have grey levels
    that are the phase fraction: a frames file of the solver (or ``source`` None: frames known to be the
    solver's) that the network took in the solver's look (as they are, inverted or level-stretched), not the
    classical segmentation or the camera-look network. A camera frame the network reads in the solver's look
    is still no phase fraction: walls, rims and texture pass the solver's labelling rule too."""
    if source is not None and not is_solver_frames(source):
        return False
    look = str(settings.get("detector", ""))
    return not (look.startswith("segmentation") or look == "camera")


def uncut(rows: np.ndarray, frame_shape) -> np.ndarray:
    """Whether each row's box stays clear of the frame's border (H, W)."""
    rows = np.asarray(rows, float).reshape(len(rows), -1) if len(rows) else np.zeros((0, 9))
    return ~edge_touching(rows[:, 2:6], frame_shape)


def ks_distance(a, b) -> float | None:
    """The two-sample Kolmogorov-Smirnov distance of two samples (None if either is empty)."""
    from scipy.stats import ks_2samp

    return float(ks_2samp(a, b).statistic) if len(a) and len(b) else None


def size_metrics(truth, rows: np.ndarray, areas: np.ndarray, frame_shape) -> dict:
    """KS distance and medians of the tracked and the solver's areas, uncut droplets only, every frame."""
    keep = uncut(rows, frame_shape)
    true_areas = np.asarray(truth["area"], float)[~np.asarray(truth["cut"], bool)]
    tracked = np.asarray(areas, float)[keep]
    return {
        "ks_distance": ks_distance(tracked, true_areas),
        "tracked_median_px2": float(np.median(tracked)) if len(tracked) else None,
        "true_median_px2": float(np.median(true_areas)) if len(true_areas) else None,
        "tracked": int(len(tracked)),
        "true": int(len(true_areas)),
    }

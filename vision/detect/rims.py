"""The native network's boxes grown through the dark rim round a light core: a droplet's outline is the rim's.

The native network was trained on the solver's look (uniform droplets on
a dark continuous phase, no rims), so on a camera frame it reads in that
look it boxes a rimmed droplet's light core, or a brightfield particle's
bright core, inside the dark ring that is the object's own edge
(BENCHMARKS.md, "The native network's boxes grown through the rim").
Each box's inscribed ellipse is taken as a core and grown by the ring
round it, to where the grey level climbs back half way from the darkest
shell to the background (vision.detect.segment.ring_width, the
segmentation's own particle rule). The ring is measured on a dozen of a
frame's boxes and their median taken for all: the rims of one field of
view are imaged alike. A ring two detected objects share (a film between
foam cells, the rims of two pressed droplets) is split between them: on
a side where another box lies within twice the ring's width, the box
grows by half the gap to it at most. Where most of the measured boxes
are dark objects (a bubble's disc: its core darker than the background)
or have no ring, the frame's boxes stay as they are. The camera-look
network was trained through the optics model to box the rim, so its
boxes are left alone (pipelines.scaling.grows_rims).
"""

from __future__ import annotations

import numpy as np

from .segment import _levels, flatten, inscribed_ellipse, ring_width

CORE = 0.5  # (rho^2 of the box's ellipse) the core whose grey says whether the object is light or dark
#: boxes of a frame whose rings are measured: the rims of one field of view are imaged alike, so their median
#: is each box's (and a frame of hundreds of droplets costs a few rings, not hundreds)
RING_SAMPLE = 12


def _ring(flat, box, level, margin) -> float:
    """The dark ring's width (px) round the light object in ``box`` (segment.ring_width from the box's
    inscribed ellipse); 0 for a dark object (its core darker than the background) or no ring."""
    ellipse = inscribed_ellipse(box, flat.shape)
    if ellipse is None:
        return 0.0
    rho2, sl = ellipse
    core = flat[sl][rho2 <= CORE]
    if not len(core) or np.median(core) < level - margin:  # a dark object: its box is its disc
        return 0.0
    return ring_width(rho2 <= 1.0, sl, flat, level, margin)


def grown_through_rims(grey: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """``boxes`` (N, 4+) x, y, w, h, ... px in ``grey``, each grown through its dark rim (module docstring):
    by the median ring of RING_SAMPLE of them, where most of those have one."""
    boxes = np.asarray(boxes, float)
    if not len(boxes):
        return boxes
    flat = flatten(grey)
    levels = _levels(flat)
    level, margin = levels[4], levels[2]
    sample = np.unique(np.linspace(0, len(boxes) - 1, min(len(boxes), RING_SAMPLE)).astype(int))
    rings = np.array([_ring(flat, boxes[k], level, margin) for k in sample])
    if np.mean(rings >= 1.0) < 0.5:  # rimless objects, or dark ones: the boxes are their outlines
        return boxes
    ring = float(np.median(rings[rings >= 1.0]))
    h, w = flat.shape
    x0, y0 = boxes[:, 0], boxes[:, 1]
    x1, y1 = x0 + boxes[:, 2], y0 + boxes[:, 3]
    out = boxes.copy()
    for i, (x, y, bw, bh) in enumerate(boxes[:, :4]):
        beside_y = (y0 < y1[i]) & (y1 > y0[i])  # boxes level with this one, left or right of it
        beside_x = (x0 < x1[i]) & (x1 > x0[i])
        beside_y[i] = beside_x[i] = False
        gaps = (
            x0[i] - x1[beside_y & (x1 <= x0[i] + ring)],  # left
            y0[i] - y1[beside_x & (y1 <= y0[i] + ring)],  # top
            x0[beside_y & (x0 >= x1[i] - ring)] - x1[i],  # right
            y0[beside_x & (y0 >= y1[i] - ring)] - y1[i],  # bottom
        )
        left, top, right, bottom = (
            min(ring, max(0.0, g[g < 2 * ring].min() / 2)) if (g < 2 * ring).any() else ring for g in gaps
        )
        nx0, ny0 = max(-0.5, x - left), max(-0.5, y - top)
        nx1, ny1 = min(w - 0.5, x + bw + right), min(h - 0.5, y + bh + bottom)
        out[i, :4] = nx0, ny0, nx1 - nx0, ny1 - ny0
    return out


class RimGrown:
    """A detector (frames -> per-frame (N, 5) detections) whose boxes are :func:`grown_through_rims`."""

    def __init__(self, detector):
        self.detector, self.batch = detector, detector.batch

    def __call__(self, frames) -> list[np.ndarray]:
        from ..conventions import as_grey

        frames = list(frames)
        return [grown_through_rims(as_grey(f), d) for f, d in zip(frames, self.detector(frames))]

"""The native network's boxes grown through the dark rim round a light core: a droplet's outline is the rim's.

The native network was trained on the solver's look (uniform droplets on
a dark continuous phase, no rims), so on a camera frame it reads in that
look it boxes a rimmed droplet's light core, or a brightfield particle's
bright core, inside the dark ring that is the object's own edge (packed
droplets boxed at 0.86-0.92 of their size, particles at 0.74). Each box's
inscribed ellipse is taken as the core and grown by the ring round it, to
where the grey level climbs back half way from the darkest shell to the
background (vision.detect.segment.ring_width, the segmentation's own
particle rule). A ring two detected objects share (a film between foam
cells, the rims of two pressed droplets) is split between them: on a side
where another box lies within twice the ring's width, the box grows by
half the gap to it at most. A dark object's box (a bubble's disc: its
core darker than the background) and an object with no ring stay as they
are. The camera-look network was trained through the optics model to box
the rim, so its boxes are left alone (pipelines.scaling.grows_rims).
"""

from __future__ import annotations

import numpy as np

from .segment import _levels, flatten, ring_width

CORE = 0.5  # (rho^2 of the box's ellipse) the core whose grey says whether the object is light or dark


def grown_through_rims(grey: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """``boxes`` (N, 4+) x, y, w, h, ... px in ``grey``, each grown through its dark rim (module docstring)."""
    boxes = np.asarray(boxes, float)
    if not len(boxes):
        return boxes
    flat = flatten(grey)
    levels = _levels(flat)
    level, margin = levels[4], levels[2]
    h, w = flat.shape
    x0, y0 = boxes[:, 0], boxes[:, 1]
    x1, y1 = x0 + boxes[:, 2], y0 + boxes[:, 3]
    out = boxes.copy()
    for i, (x, y, bw, bh) in enumerate(boxes[:, :4]):
        xa, ya = max(0, int(np.floor(x + 0.5))), max(0, int(np.floor(y + 0.5)))
        xb, yb = min(w, int(np.ceil(x + bw + 0.5))), min(h, int(np.ceil(y + bh + 0.5)))
        if xb - xa < 3 or yb - ya < 3:
            continue
        yy, xx = np.mgrid[ya:yb, xa:xb]
        rho2 = ((xx - (x + bw / 2)) / (bw / 2)) ** 2 + ((yy - (y + bh / 2)) / (bh / 2)) ** 2
        core = flat[ya:yb, xa:xb][rho2 <= CORE]
        if not len(core) or np.median(core) < level - margin:  # a dark object: its box is its disc
            continue
        ring = ring_width(rho2 <= 1.0, (slice(ya, yb), slice(xa, xb)), flat, level, margin)
        if ring < 1.0:
            continue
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

"""Sub-pixel droplet centroids from the image inside detection boxes.

A box centre is not a droplet's centre of mass: for a crescent-shaped
droplet leaving an inlet, a droplet bent in a nozzle or one whose box
includes a neighbour's corner, the two differ by several pixels. The frames
are linear in the dispersed-phase fraction c = (I - I_c)/(I_d - I_c)
(I_c, I_d: grey levels of the continuous and dispersed phases), so the
centre of mass can be read off the image, much as the solver computes its
ground truth (lbm.droplets): the frame's connected regions of c > 1/2 are
grown by ``halo`` 4-neighbour steps into the darker pixels around them (the
outer half of the diffuse interface), each pixel weighs c, and a box's
droplet is the largest region whose pixels lie mostly inside the box.
Dark droplets on a bright background (``dark=True``) are read from the
inverted grey levels. Without such a region (a faint or tiny droplet, or
droplets drawn as rims) the box centre is kept.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

_FOUR = ndimage.generate_binary_structure(2, 1)


def phase_levels(image: np.ndarray) -> tuple[float, float]:
    """(I_c, I_d): grey levels of the continuous and the dispersed phase, from the histogram.

    The 1st and 99.5th percentiles: the dark continuous phase and the bright
    droplet cores (walls, at an intermediate grey, fall between).
    """
    a = np.asarray(image)
    if a.dtype == np.uint8:  # from the histogram: 10x faster than sorting a frame
        cdf = np.cumsum(np.bincount(a.ravel(), minlength=256)) / a.size
        lo, hi = np.searchsorted(cdf, 0.01), np.searchsorted(cdf, 0.995)
    else:
        lo, hi = np.percentile(a, [1.0, 99.5])
    return float(lo), float(max(hi, lo + 1.0))


def _grow(regions: np.ndarray, steps: int) -> np.ndarray:
    """Labels grown into unlabelled pixels by ``steps`` px (4-neighbour steps, larger label wins ties).

    An approximation of "nearest region within steps px" that costs a few
    shifted maxima instead of a Euclidean distance transform.
    """
    out = regions.copy()
    for _ in range(steps):
        grown = np.zeros_like(out)
        np.maximum(grown[1:], out[:-1], out=grown[1:])
        np.maximum(grown[:-1], out[1:], out=grown[:-1])
        np.maximum(grown[:, 1:], out[:, :-1], out=grown[:, 1:])
        np.maximum(grown[:, :-1], out[:, 1:], out=grown[:, :-1])
        np.copyto(out, grown, where=out == 0)
    return out


def droplet_centroids(image: np.ndarray, boxes: np.ndarray, levels=None, halo: int = 3, dark=False) -> np.ndarray:
    """(N, 2) centroids (cx, cy) in px (pixel centres at integers) of the droplets in ``boxes``.

    image: (H, W) grey frame; boxes: (N, 4) (x, y, w, h) px with edges at pixel
    borders; levels: (I_c, I_d) or None to estimate them (:func:`phase_levels`);
    dark: the droplets are darker than the continuous phase (uint8 frames: 255 - I is read).
    The regions and their weighted moments are computed once per frame; each
    box then only picks its region.
    """
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    out = np.column_stack([boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2])
    if not len(boxes):
        return out
    if dark:
        image = np.asarray(image)
        image = 255 - image if image.dtype == np.uint8 else -image
    lo, hi = phase_levels(image) if levels is None else levels
    c = np.asarray(image, np.float32) - np.float32(lo)
    c *= np.float32(1.0 / (hi - lo))
    np.clip(c, 0.0, 1.0, out=c)
    regions, n = ndimage.label(c > 0.5, structure=_FOUR)
    if n == 0:
        return out
    owner = _grow(regions, halo).ravel()
    h, w = c.shape
    near = np.flatnonzero(owner)
    who, wgt = owner[near], c.ravel()[near]
    mass = np.maximum(np.bincount(who, wgt, minlength=n + 1), 1e-12)
    cx = np.bincount(who, wgt * (near % w), minlength=n + 1) / mass
    cy = np.bincount(who, wgt * (near // w), minlength=n + 1) / mass
    area = np.bincount(regions.ravel(), minlength=n + 1)
    for k, (x, y, bw, bh) in enumerate(boxes):
        # box pixels: columns ceil(x)..floor(x + bw) (x is an edge, pixel centres are integers)
        x0, x1 = max(0, int(np.ceil(x))), min(w - 1, int(np.floor(x + bw)))
        y0, y1 = max(0, int(np.ceil(y))), min(h - 1, int(np.floor(y + bh)))
        if x0 > x1 or y0 > y1:
            continue
        area_in = np.bincount(regions[y0 : y1 + 1, x0 : x1 + 1].ravel(), minlength=n + 1)
        area_in[0] = 0
        # mostly inside the box: this box's droplet, not a neighbour's corner
        score = np.where(area_in > 0.5 * area, area_in, 0)
        best = int(np.argmax(score))
        # a centre of mass outside its own box belongs to some other shape: keep the box centre
        if score[best] > 0 and x <= cx[best] <= x + bw and y <= cy[best] <= y + bh:
            out[k] = cx[best], cy[best]
    return out

"""Droplets measured in the image inside detection boxes: exact boxes and sub-pixel centroids.

A detector's box is a regression: in the dense tapered channel its edges
miss the droplet's by a pixel or two (LocA 0.89), and a box centre is not a
droplet's centre of mass (a crescent leaving an inlet, a droplet bent in a
nozzle, one whose box takes in a neighbour's corner). The frames are linear
in the dispersed-phase fraction c = (I - I_c)/(I_d - I_c) (I_c, I_d: grey
levels of the continuous and dispersed phases), so the droplets can be read
off the image by the rule the solver labels its ground truth with
(lbm.droplets): cores of c > 3/4 (phi > 1/2) of at least 20 px, each with
the c > 1/2 pixels nearest to it (a film between pressed droplets is split
between them), grown by ``halo`` px into the outer half of the interface
for the c-weighted centroid. :class:`MeasuredDroplets` does that once per
frame; a detection takes the measured droplet its box overlaps most (IoU
>= 1/2, one detection per droplet). A box that matches none (a faint or
tiny droplet, rims, a droplet a film cuts in the image) keeps its own box,
and its centroid is that of the largest connected c > 1/2 region lying
mostly inside it, or else the box centre. Dark droplets on a bright
background (``dark=True``) are read from the inverted grey levels.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..conventions import iou_matrix

_FOUR = ndimage.generate_binary_structure(2, 1)
CORE_FRACTION = 0.75  # c of a droplet's core: phi = 0.5, the solver's core rule (lbm.droplets)
MIN_CORE = 20  # px: smaller cores are debris of a diffuse interface, as the solver drops them
CONTAINED = 0.6  # share of the smaller of a box and a droplet's box inside the other for the box to be the
MAX_GROWTH = 4.0  # droplet's (match_within), the larger at most this many times the smaller (no texture's region)
DEBRIS_REACH = 12  # px around core-less debris searched for its nearest core first (all_labels)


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


def _fraction(image, levels, dark) -> tuple[np.ndarray, float]:
    """(dispersed-phase fraction c in [0, 1] of a frame (float32), from its two phase levels; one grey
    level in units of c: 0 for float frames)."""
    image = np.asarray(image)
    if dark:
        image = 255 - image if image.dtype == np.uint8 else -image
    lo, hi = phase_levels(image) if levels is None else levels
    c = np.asarray(image, np.float32) - np.float32(lo)
    c *= np.float32(1.0 / (hi - lo))
    quantum = 1.0 / (hi - lo) if np.issubdtype(image.dtype, np.integer) else 0.0
    return np.clip(c, 0.0, 1.0, out=c), quantum


def _nearest_core(cores: np.ndarray, m: int, regions: np.ndarray, n: int) -> np.ndarray:
    """Each pixel of the ``n`` labelled ``regions`` given to the nearest of the ``m`` labelled cores
    (Euclidean), as lbm.droplets does.

    A region holding one core is that core's; only the
    regions holding several (pressed droplets joined by a film) need the
    distance transform, computed inside each one's bounding box.
    """
    region_of = np.zeros(m + 1, np.int64)
    region_of[cores.ravel()] = regions.ravel()
    region_of[0] = 0
    count = np.bincount(region_of[1:], minlength=n + 1)
    single = np.zeros(n + 1, np.int32)
    single[region_of[1:]] = np.arange(1, m + 1)
    single[count != 1] = 0
    labels = single[regions]
    shared = np.flatnonzero(count > 1)
    boxes = ndimage.find_objects(regions) if len(shared) else []
    for r in shared:
        sl = boxes[r - 1]
        crop = cores[sl]
        _, (iy, ix) = ndimage.distance_transform_edt(crop == 0, return_indices=True)
        own = regions[sl] == r
        labels[sl][own] = crop[iy, ix][own]
    return labels


def _moments(labels: np.ndarray, n: int, c: np.ndarray, halo: int):
    """(cx, cy) px of labels 1..n: c-weighted over each label grown by ``halo`` px (index 0 unused)."""
    owner = _grow(labels, halo).ravel()
    near = np.flatnonzero(owner)
    who, wgt, w = owner[near], c.ravel()[near], c.shape[1]
    mass = np.maximum(np.bincount(who, wgt, minlength=n + 1), 1e-12)
    return np.bincount(who, wgt * (near % w), minlength=n + 1) / mass, np.bincount(
        who, wgt * (near // w), minlength=n + 1
    ) / mass


class MeasuredDroplets:
    """The droplets of one frame by the solver's labelling rule (module docstring), read off the image.

    ``boxes`` (M, 4) px (x, y, w, h, edges on pixel borders), ``centroids``
    (M, 2) px (pixel centres at integers) and ``areas`` (M,) px^2 (their c > 1/2
    pixels: the solver's phi > 0 node count) of the measured droplets;
    ``labels`` (H, W): droplet k's pixels hold k + 1 (0: none).
    image: (H, W) grey frame; levels: (I_c, I_d) or None to estimate them
    (:func:`phase_levels`); dark: droplets darker than the continuous phase.
    """

    def __init__(self, image: np.ndarray, levels=None, dark=False, halo: int = 3):
        (self.c, quantum), self.halo = _fraction(image, levels, dark), halo
        self.regions, self.n_regions = ndimage.label(self.c > 0.5, structure=_FOUR)
        self._region_moments = None
        self.boxes, self.centroids, self.areas = np.zeros((0, 4)), np.zeros((0, 2)), np.zeros(0)
        self.labels = np.zeros(self.regions.shape, np.int32)
        self._all_labels = None
        cores, n = ndimage.label(self.c > CORE_FRACTION, structure=_FOUR)
        keep = np.bincount(cores.ravel(), minlength=n + 1) >= MIN_CORE
        keep[0] = False
        m = int(keep.sum())
        if m == 0:
            return
        cores = np.where(keep, np.cumsum(keep), 0).astype(np.int32)[cores]
        self.labels = labels = _nearest_core(cores, m, self.regions, self.n_regions)
        found = ndimage.find_objects(labels, max_label=m)
        # a pixel whose grey level rounds to the threshold's (c = 1/2 within half a grey level) is as likely
        # inside as outside: it counts half, to the droplet it borders (the solver counts phi > 0 nodes)
        on_edge = (np.abs(self.c - np.float32(0.5)) <= 0.5 * quantum) & (labels == 0)
        edge_owner = _grow(labels, 1)[on_edge]
        self.areas = (
            np.bincount(labels.ravel(), minlength=m + 1)[1:] + 0.5 * np.bincount(edge_owner, minlength=m + 1)[1:]
        )
        self.boxes = np.array(
            [(xs.start - 0.5, ys.start - 0.5, xs.stop - xs.start, ys.stop - ys.start) for ys, xs in found]
        )
        cx, cy = _moments(labels, m, self.c, halo)
        self.centroids = np.column_stack([cx[1:], cy[1:]])

    def all_labels(self) -> np.ndarray:
        """``labels`` with the c > 1/2 regions that hold no core given to the nearest core too (Euclidean), as
        the solver labels every phi > 0 node (lbm.droplets): the debris of a neck about to pinch off is
        its droplet's, and the satellite it becomes overlaps that droplet's footprint. Unlike the solver,
        debris pixels farther than DEBRIS_REACH px from every core stay unlabelled (the frame's distance
        transform for them cost more than the rest of the frame's lineage)."""
        if self._all_labels is not None:
            return self._all_labels
        self._all_labels = self._with_debris_labels()
        return self._all_labels

    def _with_debris_labels(self) -> np.ndarray:
        coreless = (self.regions > 0) & (self.labels == 0)
        if not len(self.areas) or not coreless.any():
            return self.labels
        out = self.labels.copy()
        h, w = out.shape
        for r, sl in enumerate(ndimage.find_objects(np.where(coreless, self.regions, 0)), start=1):
            if sl is None:
                continue
            # the distance transform in the debris' box widened by DEBRIS_REACH px is the frame's for every
            # pixel whose nearest core it finds within that reach
            y0, x0 = max(0, sl[0].start - DEBRIS_REACH), max(0, sl[1].start - DEBRIS_REACH)
            y1, x1 = min(h, sl[0].stop + DEBRIS_REACH), min(w, sl[1].stop + DEBRIS_REACH)
            crop = self.labels[y0:y1, x0:x1]
            if crop.any():
                dist, (iy, ix) = ndimage.distance_transform_edt(crop == 0, return_indices=True)
                own = (self.regions[y0:y1, x0:x1] == r) & (dist <= DEBRIS_REACH)
                out[y0:y1, x0:x1][own] = crop[iy, ix][own]
        return out

    def with_debris(self) -> MeasuredDroplets:
        """These droplets with their boxes over :meth:`all_labels`: the solver's boxes, which take in the
        core-less debris a droplet trails (solver-look frames only: a camera frame's texture is no debris)."""
        labels = self.all_labels()
        if labels is not self.labels:
            found = ndimage.find_objects(labels, max_label=len(self.areas))
            self.boxes = np.array(
                [(xs.start - 0.5, ys.start - 0.5, xs.stop - xs.start, ys.stop - ys.start) for ys, xs in found]
            )
        return self

    def match(self, boxes: np.ndarray, min_iou: float = 0.5) -> np.ndarray:
        """(N,) index of the measured droplet each box is, or -1: one box per droplet, greedily by IoU >= min_iou."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        out = np.full(len(boxes), -1)
        if not len(boxes) or not len(self.boxes):
            return out
        iou = iou_matrix(boxes, self.boxes)
        taken = np.zeros(len(self.boxes), bool)
        for flat in np.argsort(iou, axis=None)[::-1]:
            k, j = divmod(int(flat), len(self.boxes))
            if iou[k, j] < min_iou:
                break
            if not taken[j] and out[k] < 0:
                out[k], taken[j] = j, True
        return out

    def match_within(self, boxes: np.ndarray, min_iou: float = 0.5) -> np.ndarray:
        """:meth:`match`, and then a box that matches none takes the droplet its centre lies on where one of
        the two boxes lies mostly (``CONTAINED``) inside the other, the larger at most MAX_GROWTH times the
        smaller, and no other box took it: the detector boxes a satellite of a few px smaller than its
        region, and a droplet pinching off with its neck."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        out = self.match(boxes, min_iou)
        taken = set(out[out >= 0].tolist())
        h, w = self.labels.shape
        for k in np.flatnonzero(out < 0):
            x, y, bw, bh = boxes[k]
            cx, cy = int(np.rint(x + bw / 2)), int(np.rint(y + bh / 2))
            j = self.labels[cy, cx] - 1 if 0 <= cx < w and 0 <= cy < h else -1
            if j < 0 or j in taken:
                continue
            mx, my, mw, mh = self.boxes[j]
            inter = max(0.0, min(x + bw, mx + mw) - max(x, mx)) * max(0.0, min(y + bh, my + mh) - max(y, my))
            small, large = sorted((bw * bh, mw * mh))
            if inter >= CONTAINED * small and large <= MAX_GROWTH * small:
                out[k] = j
                taken.add(j)
        return out

    def region_centroids(self, boxes: np.ndarray) -> np.ndarray:
        """(N, 2) centroids of the largest c > 1/2 region mostly inside each box, else the box centre."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        out = np.column_stack([boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2])
        n, regions = self.n_regions, self.regions
        if not len(boxes) or n == 0:
            return out
        area = np.bincount(regions.ravel(), minlength=n + 1)
        h, w = regions.shape
        picked = np.zeros(len(boxes), int)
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
            picked[k] = int(np.argmax(score)) if score.max() > 0 else 0
        centres = self._region_centres(np.unique(picked[picked > 0]))
        for k, (x, y, bw, bh) in enumerate(boxes):
            if picked[k]:
                cx, cy = centres[picked[k]]
                # a centre of mass outside its own box belongs to some other shape: keep the box centre
                if x <= cx <= x + bw and y <= cy <= y + bh:
                    out[k] = cx, cy
        return out

    def _region_centres(self, wanted) -> dict:
        """region -> (cx, cy) of the c > 1/2 regions ``wanted``, each grown by ``halo`` px (ties: larger label).

        Computed in each region's box widened by 2 halo + 1 px, which holds every label that can
        reach a pixel within ``halo`` of it in ``halo`` steps: the same as growing the whole frame.
        """
        if len(wanted) > 0.3 * self.n_regions:  # most of the frame's regions: grow the frame once
            if self._region_moments is None:
                self._region_moments = _moments(self.regions, self.n_regions, self.c, self.halo)
            cx, cy = self._region_moments
            return {int(r): (cx[r], cy[r]) for r in wanted}
        slices = ndimage.find_objects(self.regions)
        m, (h, w), out = 2 * self.halo + 1, self.regions.shape, {}
        for r in wanted:
            ys, xs = slices[r - 1]
            y0, x0 = max(0, ys.start - m), max(0, xs.start - m)
            sub = self.regions[y0 : min(h, ys.stop + m), x0 : min(w, xs.stop + m)]
            own = _grow(sub, self.halo) == r
            iy, ix = np.nonzero(own)
            wgt = self.c[y0 : y0 + sub.shape[0], x0 : x0 + sub.shape[1]][own].astype(np.float64)
            mass = max(float(wgt.sum()), 1e-12)
            out[int(r)] = (float((wgt * (ix + x0)).sum() / mass), float((wgt * (iy + y0)).sum() / mass))
        return out

    def centroids_in(self, boxes: np.ndarray, min_iou: float = 0.5) -> np.ndarray:
        """(N, 2) centroids: the measured droplet's where a box matches one, else :meth:`region_centroids`."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        j = self.match(boxes, min_iou)
        out = np.empty((len(boxes), 2))
        out[j >= 0] = self.centroids[j[j >= 0]]
        if (j < 0).any():
            out[j < 0] = self.region_centroids(boxes[j < 0])
        return out


def droplet_boxes(image: np.ndarray, boxes: np.ndarray, levels=None, dark=False, min_iou=0.5, measured=None):
    """Detection boxes (N, 4) px replaced by the measured boxes of their droplets where one matches.

    ``measured``: the frame's :class:`MeasuredDroplets`, if already computed.
    """
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    measured = measured or MeasuredDroplets(image, levels, dark)
    j = measured.match_within(boxes, min_iou)
    out = boxes.copy()
    out[j >= 0] = measured.boxes[j[j >= 0]]
    return out


def droplet_centroids(image: np.ndarray, boxes: np.ndarray, levels=None, halo: int = 3, dark=False) -> np.ndarray:
    """(N, 2) centroids (cx, cy) px of the droplets in ``boxes`` (:meth:`MeasuredDroplets.centroids_in`)."""
    return MeasuredDroplets(image, levels, dark, halo).centroids_in(boxes)

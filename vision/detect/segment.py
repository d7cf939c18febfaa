"""Classical segmentation of droplets and bubbles: a second look beside the network, for camera frames.

Cameras show droplets in a few ways the detector's training renders do not
cover, and each is one of two structures in the grey levels once the
illumination is divided out (:func:`flatten`):

- **blobs**: objects darker (backlit bubbles, dyed droplets, brightfield
  particles with a dark ring) or brighter (fluorescence, the solver's own
  look) than their surroundings; a ring closed round a light core is filled,
  so a rimmed droplet counts as its whole disc;
- **cells**: light regions enclosed by dark lines (packed emulsions and
  foams: interiors walled by rims and films), or the reverse.

Each of the seven (``HYPOTHESES``: polarity x structure, blobs strict or
faint, and a foam's polygons) yields components; touching blobs are split
at their necks by a watershed seeded by the light cores of rimmed droplets
or the maxima of the distance transform. A component counts as a droplet when it is
round enough (:func:`shape_score`: solid, its outline close to its fitted
ellipse, not a long strip), in focus and clear of the background round it,
and the score is how round: texture, walls and interstitial triangles do
not pass. Which hypothesis fits a video, and how looks are combined, is
vision.detect.segment_look's.

Boxes follow ``vision.conventions`` (x, y, w, h px, pixel centres at
integers): the box of a component's pixels, widened by half a pixel on each
side. Sizes are in input pixels: ``MIN_DIAMETER_PX`` to the frame's size.
"""

from __future__ import annotations

import dataclasses
import threading

import cv2
import numpy as np
from scipy import ndimage

from ..conventions import as_grey
from .overlay import overlay_rows

#: the illumination is the median over windows of this share of the frame's larger side
BACKGROUND_WINDOW = 0.25
#: droplets smaller than this (equivalent diameter, px) are not looked for: too few pixels to be sure
MIN_DIAMETER_PX = 7.0
#: a component covering more than this share of the frame is background, not a droplet
MAX_AREA_SHARE = 0.4
#: shape score under which a component is not a droplet (texture, walls, interstices)
MIN_SHAPE_SCORE = 0.5
#: the mean radial deviation of an outline from its ellipse (share of the radius) that scores 0 and 1: droplets
ROUND_FIT = (0.12, 0.03)
#: and cells of a foam, polygons (a regular hexagon deviates by ~3 %, a square by ~6 %)
POLYGON_FIT = (0.2, 0.06)
#: a foam's cells cover at least this share of the frame
FOAM_COVER = 0.5
#: an object the frame cuts counts when this share of its fitted ellipse is in the frame
MIN_VISIBLE = 0.5
#: longest / shortest axis of the fitted ellipse beyond which a component is a strip (a wall, a channel)
MAX_ASPECT = 4.0
#: two distance maxima are one object unless the distance between them dips below this share of a radius
NECK = 0.6
#: pieces of one component meeting along this share of the narrower's width are one object (no neck between)
NECK_LENGTH = 0.8
#: holes smaller than this share of the median hole are gaps between rings, not droplet cores
MIN_CORE_SHARE = 0.25
#: a rimmed droplet reaches this many ring widths beyond its core
RING_SLACK = 1.3
#: a blob whose outline's grey-level step is wider than this (px), or this share of its size, is out of focus
MAX_EDGE_PX = 7.0
MAX_EDGE_SHARE = 0.15
#: a cell's interior is closed by a disc of this share of its size before its shape is judged (contents at the rim)
CONTENTS_CLOSING = 0.1
#: ... by a disc of at most this radius (px) at the cell's own resolution (:func:`_closed`)
MAX_EXACT_CLOSING_PX = 12
#: a box CONTAINER_AREA times larger than another, round its centre, holds it (contents, not a droplet)
CONTAINER_AREA = 9.0
#: pixels deviating from the illumination by less than this many noise sigmas are background
NOISE_SIGMAS = 4.0
#: a cell's wall must stand this many times further off its interior than the interior varies
WALL_CONTRAST = 2.8
#: ... and a cell the frame's edge cuts, whose wall is seen round part of it only, this many times
CUT_WALL_CONTRAST = 3.5
#: a cell's interior is read as shaded (wall_contrast) where a plane explains this share of its grey levels' variance
MIN_SHADING_SHARE = 0.5
#: a blob must stand this many times further off the background's level than the background round it varies
LOCAL_CONTRAST = 4.0
#: and by less than this fraction of the illumination (weak texture under a clean sensor)
MIN_CONTRAST = 0.06
#: a bright core's dark refraction ring is its particle's edge, where the ring ends within this share of the
#: core's width (a backlit bubble's bright spot inside its dark disc is no particle's core)
MAX_RING_GROWTH = 0.5
#: where this share of a frame's bright blobs have a refraction ring, those without one are not particles
RINGED_SHARE = 0.5
#: a cell's wall is measured this many times its width out from it (vision.detect.segment.wall_half_width)
WALL_REACH = 0.3


@dataclasses.dataclass(frozen=True)
class Hypothesis:
    """What the droplets look like: darker or brighter than the background, as blobs or as cells.

    ``faint``: the structure is whatever stands clear of the background's
    noise; otherwise it must also pass Otsu's split of the frame's grey levels
    (touching or haloed objects separate there; walls always use it).
    """

    dark: bool  # the structure is darker than the background
    cells: bool  # droplets are the regions enclosed by that structure, not the structure itself
    faint: bool = False
    polygons: bool = False  # cells are a foam's polygons, which must tile the frame (FOAM_COVER)

    @property
    def ringed(self) -> bool:
        """Bright blobs: a particle's bright core, whose outline is its dark refraction ring's outer edge
        (:func:`ring_width`), found here rather than taken from another look's larger box."""
        return not self.dark and not self.cells

    @property
    def name(self) -> str:
        tone = "dark" if self.dark else "bright"
        if self.polygons:
            return f"segmentation, foam walled by {tone} films"
        if self.cells:
            return f"segmentation, cells walled by {tone} lines"
        return f"segmentation, {'faint ' if self.faint else ''}{tone} blobs"


HYPOTHESES = (
    tuple(Hypothesis(dark, False, faint) for faint in (False, True) for dark in (True, False))
    + tuple(Hypothesis(dark, True) for dark in (True, False))
    + (Hypothesis(True, True, polygons=True),)
)


#: the 4-connected structuring element scipy.ndimage's binary morphology uses by default
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _dilated(mask: np.ndarray, iterations: int) -> np.ndarray:
    """ndimage.binary_dilation(mask, iterations=...) as OpenCV computes it (the same pixels, several times faster)."""
    out = cv2.dilate(mask.astype(np.uint8), _CROSS, iterations=iterations, borderType=cv2.BORDER_CONSTANT)
    return out.astype(bool)


def _eroded(mask: np.ndarray, iterations: int = 1) -> np.ndarray:
    """ndimage.binary_erosion(mask, iterations=...): pixels outside the array count as background, as there."""
    out = cv2.erode(mask.astype(np.uint8), _CROSS, iterations=iterations, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return out.astype(bool)


def _padded(a: np.ndarray, pad: int, dtype=None) -> np.ndarray:
    """np.pad(a, pad) with zeros, as ``dtype`` (default a's): without np.pad's overhead on small masks."""
    out = np.zeros((a.shape[0] + 2 * pad, a.shape[1] + 2 * pad), dtype or a.dtype)
    out[pad : pad + a.shape[0], pad : pad + a.shape[1]] = a
    return out


def _opened(mask: np.ndarray) -> np.ndarray:
    """ndimage.binary_opening(mask, iterations=1): eroded, then dilated, by the 4-connected cross."""
    return _dilated(_eroded(mask), 1)


def _local_maxima(dist: np.ndarray) -> np.ndarray:
    """``dist == ndimage.maximum_filter(dist, size=3)``: the pixels no 8-neighbour exceeds (cv2.dilate's maximum;
    outside the array counts as lower, which gives the same maxima as the filter's mirrored border)."""
    return dist == cv2.dilate(dist, np.ones((3, 3), np.uint8))


def _label_max(values: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """(n,) ndimage.maximum(values, labels, range(1, n + 1)) of non-negative values, without its sort."""
    out = np.zeros(n + 1)
    inside = labels > 0
    np.maximum.at(out, labels[inside], values[inside])
    return out[1:]


def _median(values: np.ndarray) -> float:
    """np.median of a small 1-D sample, without its wrapper's overhead (called a few times per component)."""
    n = len(values)
    k = n // 2
    if n % 2:
        return float(np.partition(values, k)[k])
    part = np.partition(values, [k - 1, k])
    return float(0.5 * (part[k - 1] + part[k]))


def _filled(mask: np.ndarray) -> np.ndarray:
    """ndimage.binary_fill_holes(mask): the background not 4-connected to the array's border becomes ``mask``."""
    outside = _padded(~mask, 1, np.uint8)
    outside[0, :] = outside[-1, :] = outside[:, 0] = outside[:, -1] = 1
    cv2.floodFill(outside, None, (0, 0), 2, flags=4)  # the border ring is one background, reached from a corner
    return outside[1:-1, 1:-1] != 2


def _closed(comp: np.ndarray, r: int) -> np.ndarray:
    """``comp`` closed by a disc of radius ``r`` px (OpenCV's digital ellipse), its own pixels kept.

    A disc wider than MAX_EXACT_CLOSING_PX closes the mask averaged down to where the disc is that wide,
    brought back up: a closing costs the disc's area times the mask's, and the cells that large (the
    fields beside a channel, droplets over ~135 px) are closed as the exact closing would, but for a pixel
    or two along their outline, whose shape alone is judged."""
    pad = r + 1
    big = _padded(comp, pad, np.uint8)
    if r <= MAX_EXACT_CLOSING_PX:
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        return cv2.morphologyEx(big, cv2.MORPH_CLOSE, disk)[pad:-pad, pad:-pad].astype(bool) | comp
    f = MAX_EXACT_CLOSING_PX / r
    h, w = big.shape
    small = cv2.resize(big * 255, (max(1, round(w * f)), max(1, round(h * f))), interpolation=cv2.INTER_AREA) > 127
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * MAX_EXACT_CLOSING_PX + 1,) * 2)
    closed = cv2.morphologyEx(small.astype(np.uint8), cv2.MORPH_CLOSE, disk)
    return cv2.resize(closed, (w, h), interpolation=cv2.INTER_NEAREST)[pad:-pad, pad:-pad].astype(bool) | comp


def _filled_at_edges(comp: np.ndarray, cut) -> np.ndarray:
    """``comp`` with the holes the frame's edge opens filled too: a bubble's bright centre cut by the
    frame is a bite into the outline, not the outline. ``cut`` (top, bottom, left, right): the sides of
    comp's box on the frame's edge; each is closed, along the stretch comp touches it, before filling."""
    closed = _padded(comp, 1)
    for side, (line, outer) in zip(
        cut,
        (
            (closed[1], closed[0]),
            (closed[-2], closed[-1]),
            (closed[:, 1], closed[:, 0]),
            (closed[:, -2], closed[:, -1]),
        ),
    ):
        on = np.flatnonzero(line)
        if side and len(on):
            outer[on[0] : on[-1] + 1] = True
    filled = _filled(closed)[1:-1, 1:-1]
    return filled | comp


def _distance(mask: np.ndarray) -> np.ndarray:
    """The exact Euclidean distance (px, float64) of each ``mask`` pixel to the nearest pixel outside it.

    ndimage.distance_transform_edt's result, by OpenCV's exact algorithm (DIST_MASK_PRECISE), in a
    fraction of the time; float32 there, so equal to 3e-7 px.
    """
    return cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float64)


def flatten(grey: np.ndarray) -> np.ndarray:
    """The frame divided by its illumination (float32, background ~1): uneven light and vignetting undone.

    The illumination is the median of the frame over windows of
    BACKGROUND_WINDOW of its larger side (on the frame averaged down to ~128
    px, then brought back up smoothly): wider than a droplet cluster, so
    that the droplets do not count in it, narrow enough to follow a lamp's
    falloff or a shadow across the field.
    """
    g = grey.astype(np.float32) + 1.0
    h, w = g.shape
    k = max(1.0, max(h, w) / 128.0)
    small = cv2.resize(g, (max(1, round(w / k)), max(1, round(h / k))), interpolation=cv2.INTER_AREA)
    window = max(3, int(BACKGROUND_WINDOW * max(small.shape)) | 1)
    # OpenCV's median of uint8 images runs in constant time per pixel whatever the window
    light = cv2.medianBlur(np.clip(np.round(small), 1, 255).astype(np.uint8), window).astype(np.float32)
    light = cv2.GaussianBlur(light, (0, 0), window / 4)
    light = cv2.resize(light, (w, h), interpolation=cv2.INTER_LINEAR)
    return g / np.maximum(light, 1.0)


def noise_sigma(flat: np.ndarray) -> float:
    """The sensor noise of a flattened frame: the robust spread of its pixel-to-pixel differences.

    Differences of horizontal neighbours hold the noise of two pixels
    (sigma * sqrt 2) and hardly any structure (edges are a few per cent of
    the pixels), so the MAD ignores them.
    """
    d = np.diff(flat, axis=1).ravel()
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


def otsu_threshold(values: np.ndarray) -> float:
    """Otsu's threshold of a float sample: the level that best splits it into two classes."""
    lo, hi = np.percentile(values, [0.5, 99.5])
    hist, edges = np.histogram(np.clip(values, lo, hi), bins=256, range=(lo, hi + 1e-6))
    p = hist / max(1, hist.sum())
    centres = (edges[:-1] + edges[1:]) / 2
    w0 = np.cumsum(p)
    m0 = np.cumsum(p * centres)
    between = (m0[-1] * w0 - m0) ** 2 / np.maximum(w0 * (1 - w0), 1e-12)
    return float(centres[np.argmax(between)])


def background_level(flat: np.ndarray) -> float:
    """The most common grey level of a flattened frame (its histogram's mode): the background or cells."""
    hist, edges = np.histogram(flat, bins=200, range=tuple(np.percentile(flat, [0.5, 99.5])))
    hist = ndimage.uniform_filter1d(hist.astype(float), 5)
    k = int(np.argmax(hist))
    return float((edges[k] + edges[k + 1]) / 2)


def structure_mask(flat: np.ndarray, dark: bool, otsu: bool = True) -> np.ndarray:
    """Pixels darker (``dark``) or brighter than the background beyond its noise: the structure's pixels.

    What stands NOISE_SIGMAS noise sigmas (and MIN_CONTRAST) off the
    background's level; with ``otsu``, what also passes Otsu's threshold,
    where the frame splits in two classes (rims against interiors, discs
    against their halo): the texture of a droplet's contents stays inside it.
    """
    smooth, level, margin, otsu_level, _ = _levels(flat)
    threshold = level - margin if dark else level + margin
    if otsu:
        threshold = min(otsu_level, threshold) if dark else max(otsu_level, threshold)
    return smooth < threshold if dark else smooth > threshold


_last_levels = threading.local()  # one frame's _levels per thread: the hypotheses of a frame share them
#: a frame's background level and noise are measured on every k-th row (k <= 4) keeping at least this many
#: pixels: the same statistics of a few hundred thousand pixels, a quarter of the cost on a megapixel frame
LEVEL_SAMPLE_PX = 160_000


def _sampled_rows(image: np.ndarray) -> np.ndarray:
    """Every k-th row of ``image``: k = 1-4, as many rows as keep LEVEL_SAMPLE_PX pixels (whole rows, so the
    noise's horizontal neighbour differences stay those of the frame)."""
    return image[:: int(np.clip(image.size // LEVEL_SAMPLE_PX, 1, 4))]


def _levels(flat: np.ndarray) -> tuple:
    """(the frame blurred by 1 px, its background level, the noise margin, Otsu's threshold, the unblurred
    frame's background level) of a flattened frame, computed once for all the hypotheses segmenting it."""
    cached = getattr(_last_levels, "value", None)
    if cached is not None and cached[0] is flat:
        return cached[1]
    smooth = cv2.GaussianBlur(flat, (0, 0), 1.0)
    # the noise left after the 1 px blur: a Gaussian of sigma s averages it down by 2 sqrt(pi) s
    rows, smooth_rows = _sampled_rows(flat), _sampled_rows(smooth)
    level, margin = background_level(smooth_rows), max(NOISE_SIGMAS * noise_sigma(rows) / 3.545, MIN_CONTRAST)
    otsu = otsu_threshold(smooth[:: max(1, smooth.shape[0] // 256), :: max(1, smooth.shape[1] // 256)].ravel())
    _last_levels.value = (flat, (smooth, level, margin, otsu, background_level(rows)))
    return _last_levels.value[1]


def _centres(dist: np.ndarray) -> np.ndarray:
    """Markers (int32 labels) of the objects in a distance transform: one per maximum, necks kept.

    Two maxima are one object's when the distance along the segment between
    them never falls below NECK of the smaller one's: a strip or an elongated
    droplet has a ridge of maxima at one height; two touching discs meet at a
    neck far below their radii.
    """
    from scipy.spatial import cKDTree

    peaks = _local_maxima(dist) & (dist >= MIN_DIAMETER_PX / 2)
    plateaus, n = ndimage.label(peaks, structure=np.ones((3, 3)))
    if n < 2:
        return plateaus.astype(np.int32)
    at = np.flatnonzero(plateaus)  # the plateaus' centres (ndimage.center_of_mass of the peaks, by counts)
    which, count = plateaus.ravel()[at], np.bincount(plateaus.ravel()[at], minlength=n + 1)[1:]
    width = dist.shape[1]
    pos = np.column_stack(
        [np.bincount(which, at // width, n + 1)[1:] / count, np.bincount(which, at % width, n + 1)[1:] / count]
    )
    r = _label_max(dist, plateaus, n)
    # pairs close enough to overlap; a ridge's maxima are a pixel or two apart, so the search radius
    # need not reach the largest object's diameter (its ridge chains its maxima together)
    reach = min(2.0 * r.max(), 2.0 * np.percentile(r, 95) + 2.0)
    pairs = cKDTree(pos).query_pairs(reach, output_type="ndarray").reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    near = np.hypot(*(pos[i] - pos[j]).T) <= r[i] + r[j]
    i, j = i[near], j[near]
    t = np.linspace(0.0, 1.0, 16)[None, :, None]
    line = np.round(pos[i][:, None] + t * (pos[j] - pos[i])[:, None]).astype(int)  # (pairs, 16, 2)
    ridge = dist[line[..., 0], line[..., 1]].min(1) >= NECK * np.minimum(r[i], r[j])
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(ridge.sum()), (i[ridge], j[ridge])), shape=(n, n))
    _, merged = connected_components(graph, directed=False)
    return np.where(plateaus > 0, merged[np.maximum(plateaus - 1, 0)] + 1, 0).astype(np.int32)


def _split_touching(mask: np.ndarray, cores: np.ndarray | None = None) -> np.ndarray:
    """Labels of ``mask``'s components, touching round objects split at their necks (watershed).

    ``cores``: the light centres of rimmed droplets (holes the filling
    closed), one per droplet; they seed their components, and the
    components without one are seeded by their distance maxima.
    """
    dist = _distance(mask)
    markers = _centres(dist)
    height = dist.max() - dist  # a rimmed droplet's basin is where its core is nearest, a blob's round its centre
    if cores is not None and cores.any():
        comp = ndimage.label(mask)[0]
        seeds, n_seeds = ndimage.label(cores)
        # the gaps between three touching rings are holes too, far smaller than a droplet's core
        area = np.bincount(seeds.ravel(), minlength=n_seeds + 1)[1:].astype(float)
        kept = np.concatenate([[False], area >= MIN_CORE_SHARE * np.median(area)])
        cores = kept[seeds]
        seeds, n_seeds = ndimage.label(cores)
        to_core = _distance(~cores)
        # a ring of width t round each core: pixels of the ring lie 0-t from it, t / 2 at the median
        ring = 2.0 * np.median(to_core[mask & ~cores & (to_core < 3 * np.sqrt(np.median(area)))])
        mask = mask & ~((to_core > RING_SLACK * ring) & np.isin(comp, np.unique(comp[cores])))
        comp = ndimage.label(mask)[0]
        held = np.zeros(int(comp.max()) + 1, bool)
        held[np.unique(comp[cores])] = True
        held = held[comp]
        markers = np.where(held, seeds, np.where(markers > 0, markers + n_seeds, 0)).astype(np.int32)
        height = np.where(held, to_core, height)
    if markers.max() == 0:
        return ndimage.label(mask)[0].astype(np.int32)
    return merged_without_necks(_flooded(height, markers, mask))


def _flooded(height: np.ndarray, markers: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """skimage's watershed(height, markers, mask=mask): each object floods from its seeds up its own relief,
    background pixels are no basin's.

    Flooding never crosses the mask's background, so each 4-connected object floods alone: one with a
    single seed is that seed's whole, one with none nobody's, and only those with several are flooded,
    each in its own box (the same pixels as the frame's watershed, in a fraction of its time). A seed
    that lies across several objects is one seed in each, which keeps its label.
    """
    from skimage.segmentation import watershed

    comp, n = ndimage.label(mask)
    at = np.flatnonzero((markers > 0) & mask)
    pair = markers.ravel()[at].astype(np.int64) * (n + 1) + comp.ravel()[at]
    pairs, inverse = np.unique(pair, return_inverse=True)
    label_of = np.concatenate([[0], pairs // (n + 1)]).astype(np.int32)  # each split seed's marker label
    comp_of = pairs % (n + 1)  # and its object
    split = np.zeros(markers.size, np.int32)
    split[at] = inverse.ravel() + 1
    split = split.reshape(markers.shape)
    seeds = np.bincount(comp_of, minlength=n + 1)
    single = np.zeros(n + 1, np.int32)
    one = seeds[comp_of] == 1
    single[comp_of[one]] = label_of[1:][one]
    out = single[comp]
    boxes = ndimage.find_objects(comp)
    for c in np.flatnonzero(seeds > 1):
        sl = boxes[c - 1]
        own = comp[sl] == c
        flooded = watershed(height[sl], np.where(own, split[sl], 0), mask=own)
        out[sl][own] = label_of[flooded[own]]
    return out.astype(np.int32)


def merged_without_necks(labels: np.ndarray) -> np.ndarray:
    """``labels`` with the pieces joined that the watershed split where there is no neck.

    Two touching round objects meet along a line much shorter than either is
    wide; a strip (a channel, a wall's gap) that the watershed cut into
    pieces meets its next piece along its whole width. Pieces whose shared
    boundary is at least NECK_LENGTH of the narrower one's width (the
    diameter of the largest disc inside it) are one object.
    """
    n = int(labels.max())
    if n < 2:
        return labels
    pairs = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        across = (a != b) & (a > 0) & (b > 0)
        pairs.append(np.stack([np.minimum(a[across], b[across]), np.maximum(a[across], b[across])], 1))
    pairs = np.concatenate(pairs)
    if not len(pairs):
        return labels
    unique, length = np.unique(pairs, axis=0, return_counts=True)
    i, j = unique[:, 0], unique[:, 1]
    # each piece's width: the diameter of the largest disc inside it, its neighbours' pixels counted out
    seam = np.zeros(labels.shape, bool)
    for axis in (0, 1):
        for shift in (1, -1):
            other = np.roll(labels, shift, axis)
            seam |= (other != labels) & (other > 0)
    inside = _distance((labels > 0) & ~seam)
    width = np.zeros(n + 1)
    width[1:] = 2.0 * _label_max(inside, labels, n)
    join = length >= NECK_LENGTH * np.minimum(width[i], width[j])
    if not join.any():
        return labels
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(join.sum()), (i[join], j[join])), shape=(n + 1, n + 1))
    _, root = connected_components(graph, directed=False)
    relabel = np.concatenate([[0], np.unique(root[1:], return_inverse=True)[1] + 1]).astype(np.int32)
    return relabel[labels]


def shape_score(component: np.ndarray, polygons: bool = False, cut=(False, False, False, False)) -> tuple[float, float]:
    """(score in [0, 1], aspect) of one component's pixel mask (padded by 1): how surely it is a droplet's outline.

    The product of its solidity mapped from [0.8, 0.95] to [0, 1] and its
    outline's fit to the ellipse of the same moments (mean radial deviation
    mapped from ROUND_FIT[0] to ROUND_FIT[1] of the radius onto [0, 1]; from
    POLYGON_FIT's with ``polygons``: a foam's cells); 0 for strips
    (aspect > MAX_ASPECT). ``cut`` (top, bottom, left, right): the sides
    where the frame cuts the object; its outline there is the frame's, and
    the rest is fitted by its own ellipse (cv2.fitEllipse) instead.
    """
    as_bytes = component.astype(np.uint8)
    cnts, _ = cv2.findContours(as_bytes, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(cnts, key=cv2.contourArea) if len(cnts) > 1 else cnts[0]
    top, bottom, left, right = cut
    if (top and bottom) or (left and right):  # across the frame: a strip, or too little outline to tell
        return 0.0, np.inf
    if any(cut):
        return _cut_shape_score(component, c, polygons, cut)
    m = cv2.moments(as_bytes, binaryImage=True)
    area = float(m["m00"])
    convex = cv2.convexHull(c)
    hull = cv2.contourArea(convex) + 0.5 * cv2.arcLength(convex, True) + 1.0
    solidity = min(1.0, area / hull)
    mean = np.array([m["m10"], m["m01"]]) / m["m00"]
    # the sample covariance (np.cov's N - 1) of the pixel positions, from the central moments
    cov = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / (area - 1) if area > 2 else np.eye(2)
    evals, evecs = np.linalg.eigh(cov + 1e-6 * np.eye(2))
    axes = 2.0 * np.sqrt(np.maximum(evals, 1e-6))  # semi-axes of the ellipse of the same moments
    aspect = float(axes[1] / axes[0])
    if aspect > MAX_ASPECT:
        return 0.0, aspect
    pts = c[:, 0, :].astype(float) - mean
    local = pts @ evecs  # along the axes
    rho = np.sqrt((local[:, 0] / axes[0]) ** 2 + (local[:, 1] / axes[1]) ** 2)
    deviation = float(np.mean(np.abs(rho - _median(rho))))
    worst, best = POLYGON_FIT if polygons else ROUND_FIT
    fit = np.clip((worst - deviation) / (worst - best), 0.0, 1.0)
    solid = np.clip((solidity - 0.8) / 0.15, 0.0, 1.0)
    return float(fit * solid), aspect


def _cut_shape_score(component, contour, polygons, cut) -> tuple[float, float]:
    """shape_score of an object the frame cuts: its visible outline against the ellipse fitted to it."""
    h, w = component.shape
    pts = contour[:, 0, :].astype(float)
    on_frame = np.zeros(len(pts), bool)
    top, bottom, left, right = cut
    on_frame |= (pts[:, 1] <= 1) if top else False
    on_frame |= (pts[:, 1] >= h - 2) if bottom else False
    on_frame |= (pts[:, 0] <= 1) if left else False
    on_frame |= (pts[:, 0] >= w - 2) if right else False
    arc = pts[~on_frame]
    if len(arc) < 8:
        return 0.0, np.inf
    (cx, cy), (d1, d2), angle = cv2.fitEllipse(arc.astype(np.float32))
    if not (np.isfinite(d1) and np.isfinite(d2)) or min(d1, d2) < 2:
        return 0.0, np.inf
    aspect = float(max(d1, d2) / min(d1, d2))
    # at least half the object in the frame: a sliver's ellipse is guessed from too little of its outline
    if aspect > MAX_ASPECT or component.sum() < MIN_VISIBLE * np.pi * d1 * d2 / 4:
        return 0.0, aspect
    t = np.deg2rad(angle)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    local = (arc - [cx, cy]) @ rot
    rho = np.sqrt((local[:, 0] / (d1 / 2)) ** 2 + (local[:, 1] / (d2 / 2)) ** 2)
    deviation = float(np.mean(np.abs(rho - 1.0)))
    worst, best = POLYGON_FIT if polygons else ROUND_FIT
    fit = np.clip((worst - deviation) / (worst - best), 0.0, 1.0)
    hull = cv2.contourArea(cv2.convexHull(contour)) + 1.0
    solid = np.clip((min(1.0, component.sum() / hull) - 0.8) / 0.15, 0.0, 1.0)
    return float(fit * solid), aspect


def without_overlay(grey: np.ndarray) -> np.ndarray:
    """The frame with the camera's text strips (vision.detect.overlay) set to the picture's median grey."""
    top, bottom = overlay_rows(grey)
    if not (top or bottom):
        return grey
    grey = grey.copy()
    level = np.median(grey[top : len(grey) - bottom])
    grey[:top], grey[len(grey) - bottom :] = level, level
    return grey


def wall_ridges(walls: np.ndarray) -> np.ndarray:
    """The walls' half width (px) along their ridges (the distance transform's local maxima), 0 elsewhere."""
    dist = _distance(walls)
    return np.where(walls & _local_maxima(dist), dist, 0.0)


def wall_half_width(ridges: np.ndarray, comp: np.ndarray, sl) -> float:
    """Half the width (px) of the wall round one cell: the median of :func:`wall_ridges` in a band round it.

    Measured round each cell, not over the frame: a particle's refraction
    ring is thinner than the mottle of the background the same threshold
    takes in, and rims differ between droplets. The band reaches
    WALL_REACH of the cell's width out (at least 3 px, past a thin rim's
    ridge); no ridge there, the frame's median.
    """
    reach = max(3, int(np.ceil(WALL_REACH * np.sqrt(comp.sum()))))
    inside, (patch,) = _around(comp, sl, reach, ridges)
    near = patch[_dilated(inside, reach) & ~inside]
    near = near[near > 0]
    if len(near):
        return _median(near)
    every = ridges[ridges > 0]
    return _median(every) if len(every) else 0.5


def object_labels(flat: np.ndarray, hypothesis: Hypothesis) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """(labels, ridges, structure): the candidate objects of a flattened frame, the walls' :func:`wall_ridges`
    between cells (None for blobs) and the structure mask they came from.

    A cell's droplet reaches halfway into the wall round it (the middle of the
    rim it shares with a neighbour; :func:`wall_half_width`); a blob's outline
    is its own.
    """
    mask = structure_mask(flat, hypothesis.dark, otsu=not hypothesis.faint)
    if hypothesis.cells:
        # the walls closed by one pixel so a faint gap does not join two cells
        walls = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        cells = _split_touching(_opened(~walls))
        return cells, wall_ridges(walls), mask
    opened = _opened(mask)
    objects = _filled(opened)
    cores = _opened(objects & ~opened)
    return _split_touching(objects, cores), None, mask


def _around(comp: np.ndarray, sl, pad: int, *images) -> tuple[np.ndarray, list]:
    """(the component's mask, the images' patches) over its box widened by ``pad`` px (clipped to the frame)."""
    shape = images[0].shape
    y0, x0 = max(0, sl[0].start - pad), max(0, sl[1].start - pad)
    y1, x1 = min(shape[0], sl[0].stop + pad), min(shape[1], sl[1].stop + pad)
    inside = np.zeros((y1 - y0, x1 - x0), bool)
    inside[sl[0].start - y0 : sl[0].stop - y0, sl[1].start - x0 : sl[1].stop - x0] = comp
    return inside, [im[y0:y1, x0:x1] for im in images]


def _spread(values: np.ndarray) -> float:
    """The robust standard deviation (1.4826 MAD) of a sample, floored at 1e-3."""
    return float(1.4826 * _median(np.abs(values - _median(values)))) + 1e-3


def edge_width(flat: np.ndarray, comp: np.ndarray, sl) -> float:
    """How wide (px) the grey-level step at a component's outline is: its contrast over the mean gradient there.

    An object in focus steps within a few pixels; out-of-focus dust and the
    mottle of a background ramp over many.
    """
    inside, (patch,) = _around(comp, sl, 4, flat)
    patch = cv2.GaussianBlur(patch, (0, 0), 1.0)
    ring = _dilated(inside, 3) & ~_dilated(inside, 1)
    outline = inside & ~_eroded(inside)
    if not ring.any() or not outline.any():
        return 0.0
    gy, gx = np.gradient(patch)
    gradient = float(np.mean(np.hypot(gx, gy)[outline])) + 1e-6
    return abs(_median(patch[inside]) - _median(patch[ring])) / gradient


def inscribed_ellipse(box, shape, min_px: int = 3):
    """(rho^2, slice): the squared elliptical radius of each pixel of ``box`` (x, y, w, h px) in a frame of
    ``shape`` (H, W) from the centre of the ellipse inscribed in it (<= 1 inside it), and the box's pixels;
    None where the box spans fewer than ``min_px`` pixels either way."""
    x, y, bw, bh = box[:4]
    h, w = shape
    x0, y0 = int(max(0, np.floor(x + 0.5))), int(max(0, np.floor(y + 0.5)))
    x1, y1 = int(min(w, np.ceil(x + bw + 0.5))), int(min(h, np.ceil(y + bh + 0.5)))
    if x1 - x0 < min_px or y1 - y0 < min_px:
        return None
    yy, xx = np.mgrid[y0:y1, x0:x1]
    rho2 = ((xx - x - bw / 2) / (bw / 2)) ** 2 + ((yy - y - bh / 2) / (bh / 2)) ** 2
    return rho2, (slice(y0, y1), slice(x0, x1))


def defocus(flat: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Each box's :func:`edge_width` over the width an in-focus object's step may have (MAX_EDGE_PX, or
    MAX_EDGE_SHARE of its size): over 1, out of focus. The object is the ellipse inscribed in its box, in a
    flattened frame (:func:`flatten`); boxes under 4 px are left out."""
    out = []
    for box in np.asarray(boxes, float).reshape(-1, 5):
        ellipse = inscribed_ellipse(box, flat.shape, min_px=4)
        if ellipse is None:
            continue
        comp = ellipse[0] <= 1.0
        limit = max(MAX_EDGE_PX, MAX_EDGE_SHARE * np.sqrt(comp.sum()))
        out.append(edge_width(flat, comp, ellipse[1]) / limit)
    return np.array(out)


def local_contrast(flat, comp, sl, structure, level) -> float:
    """How far a blob's structure stands off the background's level, over the spread of the background round it.

    The background round it is the ring 3-8 px outside the blob, less any
    structure there (a neighbour's rim): the mottle a texture blob is made of
    varies about as much as the blob stands out; a droplet's rim stands far
    beyond it.
    """
    inside, (patch, struct) = _around(comp, sl, 9, flat, structure)
    ring = _dilated(inside, 8) & ~_dilated(inside, 3) & ~struct
    own = inside & struct
    if ring.sum() < 8 or not own.any():
        return np.inf
    return float(np.mean(np.abs(patch[own] - level)) / _spread(patch[ring]))


def wall_contrast(flat, comp, sl, structure) -> float:
    """How far the wall round a cell stands off the cell's interior, over how much that interior varies.

    A droplet's rim or a foam's film is far darker (or brighter) than the
    droplet's core is uneven; the patches a mottled background encloses
    differ from their surroundings by about as much as they vary inside. The
    interior's variation is taken about the plane that fits its grey levels
    (:func:`_detrended`): light falling across a droplet shades its interior
    from one side to the other, which is no texture.
    """
    inside, (patch, struct) = _around(comp, sl, 4, flat, structure)
    wall = _dilated(inside, 3) & ~inside & struct
    # the interior less its contents (cells, beads: the structure's specks the filling took in)
    core = _eroded(inside, 2) & ~struct
    if wall.sum() < 8 or core.sum() < 8:
        return np.inf
    values = patch[core]
    return float(abs(_median(patch[wall]) - _median(values)) / _spread(_detrended(core, values)))


def _detrended(where: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (of the pixels of the mask ``where``, in its order) less the least-squares plane through them,
    where that plane explains MIN_SHADING_SHARE of their variance; else ``values`` as they are."""
    ys, xs = np.nonzero(where)
    x, y, v = xs - xs.mean(), ys - ys.mean(), values - values.mean()
    sxx, syy, sxy = x @ x, y @ y, x @ y
    det = sxx * syy - sxy * sxy
    if det <= 1e-9:  # the pixels on one line: no plane to fit
        return values
    sxv, syv = x @ v, y @ v
    a, b = (syy * sxv - sxy * syv) / det, (sxx * syv - sxy * sxv) / det
    residual = v - a * x - b * y
    # a lit droplet's shading is most of its interior's variation; mottle that happens to slope is not
    return residual if residual @ residual <= (1.0 - MIN_SHADING_SHARE) * (v @ v) else values


def ring_width(comp: np.ndarray, sl, flat: np.ndarray, level: float, margin: float) -> float:
    """How wide (px) the dark ring round a bright blob is, out from the blob's outline: 0 where there is none.

    A particle in brightfield is a bright core (light focused through it)
    inside a dark ring (light refracted away at its edge); the ring is the
    particle's, so its outline is the ring's outer edge: where the mean grey
    level of 1 px shells round the blob, past the darkest, climbs back half
    way to the background's ``level``. No ring: the darkest shell is within
    ``margin`` (the noise) of the background, or the ring does not end within
    MAX_RING_GROWTH of the blob's width (the bright spot of a backlit
    bubble's dark disc, a bright droplet in a dark channel).
    """
    reach = int(np.ceil(MAX_RING_GROWTH * max(comp.shape))) + 2
    inside, (patch,) = _around(comp, sl, reach, flat)
    dist = np.ceil(_distance(~inside)).astype(np.int64).ravel()
    count = np.bincount(dist, minlength=reach + 1)[1 : reach + 1]
    mean = np.bincount(dist, weights=patch.ravel(), minlength=reach + 1)[1 : reach + 1] / np.maximum(count, 1)
    darkest = int(np.argmin(mean[: reach - 1]))
    if mean[darkest] > level - margin:
        return 0.0
    half = 0.5 * (level + mean[darkest])
    up = np.flatnonzero(mean[darkest:] >= half)
    if not len(up) or not count[darkest + up[0]]:
        return 0.0
    k = darkest + int(up[0])  # shell k + 1 (centred k + 0.5 px out) is the first back over half
    f = (half - mean[k - 1]) / max(mean[k] - mean[k - 1], 1e-6)
    return float(k - 0.5 + f)


def _half_level_pixels(sl, smooth, level, dark, ys, xs):
    """(ys, xs) of a blob's pixels beyond the level half way between the background's and the blob's own
    (its 5th / 95th percentile): its outline where the step is half done, as an edge is measured, rather
    than where the noise margin the mask was thresholded at lies, a pixel or two out in the step's tail.
    The given pixels where none are beyond it."""
    values = smooth[sl][ys, xs]
    own = np.percentile(values, 5 if dark else 95)
    half = 0.5 * (level + own)
    beyond = values < half if dark else values > half
    return (ys[beyond], xs[beyond]) if beyond.any() else (ys, xs)


def segment(frame, hypothesis: Hypothesis, flat: np.ndarray | None = None) -> np.ndarray:
    """(N, 5) boxes ``x, y, w, h, score`` of the droplets ``hypothesis`` finds in one frame."""
    grey = without_overlay(as_grey(frame))
    flat = flatten(grey) if flat is None else flat
    labels, ridges, structure = object_labels(flat, hypothesis)
    levels = _levels(flat)
    level, noise = levels[4], levels[2]
    h, w = grey.shape
    min_area = np.pi * (MIN_DIAMETER_PX / 2) ** 2
    out, rings, covered = [], [], 0
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        comp = labels[sl] == k
        area = comp.sum()
        if area < min_area or area > MAX_AREA_SHARE * h * w:
            continue
        if hypothesis.cells:
            comp = _filled(comp)  # droplet contents (cells, beads) are not walls
            # contents touching the rim bite into the interior: closed at a tenth of the cell's size
            comp = _closed(comp, max(1, int(round(CONTENTS_CLOSING * np.sqrt(area)))))
        cut = (sl[0].start <= 1, sl[0].stop >= h - 1, sl[1].start <= 1, sl[1].stop >= w - 1)  # the opening's pixel
        if not hypothesis.cells and any(cut):
            comp = _filled_at_edges(comp, cut)
        score, _ = shape_score(_padded(comp, 1), polygons=hypothesis.polygons, cut=cut)
        if score < MIN_SHAPE_SCORE:
            continue
        if hypothesis.cells and wall_contrast(flat, comp, sl, structure) < (
            CUT_WALL_CONTRAST if any(cut) else WALL_CONTRAST
        ):
            continue
        if not hypothesis.cells:
            if edge_width(flat, comp, sl) > max(MAX_EDGE_PX, MAX_EDGE_SHARE * np.sqrt(area)):
                continue
            if local_contrast(flat, comp, sl, structure, level) < LOCAL_CONTRAST:
                continue
        covered += comp.sum()
        ys, xs = np.nonzero(comp)
        if hypothesis.cells:  # the wall's middle; the dilation that closed the walls undone
            out_by = 1.0 + wall_half_width(ridges, comp, sl)
        elif hypothesis.ringed:
            out_by = ring_width(comp, sl, flat, level, noise)
            if out_by >= 1.0:
                # a particle is its core and its ring, and its shape the ring's outer outline: scored on the
                # core grown by the ring (an 8 px core's pixels alone make a perfect disc score 0.65-0.75)
                r = int(round(out_by))
                disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
                grown = cv2.dilate(_padded(comp, r + 1, np.uint8), disk)
                score = max(score, shape_score(grown, cut=cut)[0])
        else:
            out_by = 0.0
            ys, xs = _half_level_pixels(sl, levels[0], level, hypothesis.dark, ys, xs)
        x0, y0 = sl[1].start + xs.min() - 0.5 - out_by, sl[0].start + ys.min() - 0.5 - out_by
        x1, y1 = x0 + np.ptp(xs) + 1.0 + 2 * out_by, y0 + np.ptp(ys) + 1.0 + 2 * out_by
        x0, y0, x1, y1 = max(x0, -0.5), max(y0, -0.5), min(x1, w - 0.5), min(y1, h - 0.5)  # in the frame
        out.append((x0, y0, x1 - x0, y1 - y0, score))
        rings.append(out_by > 0)
    if hypothesis.ringed and np.mean(rings or [0]) >= RINGED_SHARE:
        # particles in one field of view are imaged alike: where most have a refraction ring, a bright
        # blob without one is a light patch of the background's mottle
        out = [box for box, ringed in zip(out, rings) if ringed]
    boxes = drop_nested(np.array(out, np.float32).reshape(-1, 5))
    if hypothesis.polygons and covered < FOAM_COVER * h * w:
        return boxes[:0]  # polygons that do not tile the frame are the gaps of a channel, not a foam
    return boxes


def centred_inside(boxes: np.ndarray, box) -> np.ndarray:
    """Whether each of ``boxes`` (x, y, w, h, ...) has its centre inside the ellipse inscribed in ``box``."""
    x, y, w, h = box[:4]
    cx, cy = boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2
    return ((cx - x - w / 2) / (w / 2)) ** 2 + ((cy - y - h / 2) / (h / 2)) ** 2 < 1.0


def drop_nested(boxes: np.ndarray) -> np.ndarray:
    """``boxes`` without those centred inside the ellipse of a box CONTAINER_AREA times larger (contents)."""
    if len(boxes) < 2:
        return boxes
    area = boxes[:, 2] * boxes[:, 3]
    nested = np.zeros(len(boxes), bool)
    for k in np.flatnonzero(area >= CONTAINER_AREA * area.min()):
        nested |= centred_inside(boxes, boxes[k]) & (area * CONTAINER_AREA <= area[k])
    return boxes[~nested]

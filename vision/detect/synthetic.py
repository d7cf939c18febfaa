"""Synthetic training images of droplets, with YOLO labels, deterministic for a seed.

Six named recipes:

* ``paper`` (Durve et al.): 1040 x 450 images, 7 droplets of varying aspect
  ratio placed at random on a uniformly dark background;
* ``emulsion`` (default): what our solver frames contain: from a few
  droplets up to dense hexagonal packings whose neighbours are separated by
  thin dark films, deformed outlines (ellipses with polar harmonics), a
  smooth tanh interface, channel walls (straight or tapered) at a distinct
  grey level, mild noise and contrast changes. Droplet sizes match the
  frames' pixel scale (diameters 20-50 px; yolov3-tiny's finest grid has a 16 px stride,
  so a dense packing of smaller droplets puts several in one cell);
* ``foam``: squeezed foams (Voronoi cells of a compressed, rotated,
  sheared and bent lattice with rounded corners: the polygonal, elongated
  droplets of a jammed emulsion pushed through a nozzle) with break-up
  debris;
* ``emulsion+foam``: the emulsion recipe with 30 % foam tiles;
* ``camera``: emulsion+foam with 60 % of the tiles in a random camera look
  (polarity, rims, contrast, illumination, blur, noise, JPEG:
  vision.detect.appearance): the shipped detector's last fine-tuning set
  (see vision/models/yolov3-tiny-droplet.json);
* ``optics``: half the tiles scenes of vision.detect.optics_scenes (rimmed,
  packed and dilute droplets, foams, backlit and binarised bubbles,
  brightfield particles, channels, bare texture, as cameras show them),
  half the camera recipe's tiles, so the solver's look stays in the mix.

Every recipe composes its droplets as one phase field, as the solver has
one: the dispersed-phase fractions (1 + phi)/2 of the droplets add up, so
where two pressed droplets' interfaces overlap the film between them can
have phi > 0. Labels follow the solver's ground-truth rule (lbm.droplets,
restated in :func:`droplet_boxes`): cores phi > 0.5 of at least 20 px, each
phi > 0 pixel given to the nearest core, so a box reaches into a thin film as
far as the solver's box does. The first recipes gave every droplet the box
of its own phi > 0 pixels and composed them by the maximum; a detector
trained that way drew boxes 2-3 px too narrow (mean) in dense packings,
which cost most of its AP on the tapered channel (0.844; 0.959 after
two rounds of fine-tuning on the solver-consistent labels). Dense and foam tiles also get
satellite droplets (radius 3-6 px) in their gaps, the debris of break-up.

Grey levels imitate the frames (continuous phase ~20, droplets ~230, walls
~110, linear in phi, see lbm.render) without importing lbm.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from ..conventions import interface_phi
from .appearance import camera_image

RECIPES = ("emulsion", "paper", "foam", "emulsion+foam", "camera", "optics")


@dataclasses.dataclass
class Droplet:
    cx: float
    cy: float
    a: float  # semi-axis along the orientation (px)
    b: float
    angle: float
    harm: np.ndarray  # polar harmonic amplitudes (k = 2..5)
    phase: np.ndarray


def _droplet_phi(d: Droplet, xx, yy, width):
    dx, dy = xx - d.cx, yy - d.cy
    c, s = np.cos(d.angle), np.sin(d.angle)
    u, v = dx * c + dy * s, -dx * s + dy * c
    theta = np.arctan2(v, u)
    outline = 1 + sum(h * np.cos((k + 2) * theta + p) for k, (h, p) in enumerate(zip(d.harm, d.phase)))
    rho = np.sqrt((u / d.a) ** 2 + (v / d.b) ** 2) / outline
    return interface_phi((rho - 1) * np.sqrt(d.a * d.b), width)


# The solver's ground-truth rule (lbm.droplets), restated here because vision
# does not import lbm: cores are 4-connected components of phi > CORE_PHI of
# at least MIN_CORE nodes; every phi > 0 node belongs to the nearest core.
CORE_PHI = 0.5
MIN_CORE = 20
_FOUR = ndimage.generate_binary_structure(2, 1)


def droplet_boxes(phi: np.ndarray, fluid: np.ndarray) -> np.ndarray:
    """(N, 4) boxes (x, y, w, h, px, edges at pixel borders) of the droplets of a phase field.

    Labelled as the solver labels its ground truth, so that a film thinner
    than the interface (phi > 0 between two pressed droplets) is split
    between its two droplets instead of ending each box at its own phi = 0
    contour: the synthetic boxes then reach as far into the films as the
    solver's boxes do.
    """
    cores, n = ndimage.label((phi > CORE_PHI) & fluid, structure=_FOUR)
    if n == 0:
        return np.zeros((0, 4))
    sizes = np.bincount(cores.ravel(), minlength=n + 1)
    keep = sizes >= MIN_CORE
    keep[0] = False
    remap = np.zeros(n + 1, np.int32)
    remap[keep] = np.arange(1, keep.sum() + 1)
    cores = remap[cores]
    if not keep.any():
        return np.zeros((0, 4))
    _, (iy, ix) = ndimage.distance_transform_edt(cores == 0, return_indices=True)
    labels = np.where((phi > 0) & fluid, cores[iy, ix], 0)
    boxes = [
        (xs.start - 0.5, ys.start - 0.5, xs.stop - xs.start, ys.stop - ys.start)
        for ys, xs in (sl for sl in ndimage.find_objects(labels) if sl is not None)
    ]
    return np.array(boxes, float).reshape(-1, 4)


def _disk_phi(cx, cy, r, shape, width):
    """Phase-field patch (x0, y0, phi) of a small round droplet of radius r px."""
    h, w = shape
    x0, x1 = int(max(0, cx - r - 4)), int(min(w, cx + r + 5))
    y0, y1 = int(max(0, cy - r - 4)), int(min(h, cy + r + 5))
    yy, xx = np.mgrid[y0:y1, x0:x1].astype(float)
    return x0, y0, interface_phi(np.hypot(xx - cx, yy - cy) - r, width)


def satellites(conc, fluid, rng, n, width, radius=(3.0, 6.0)):
    """Up to n satellite droplets (radius px) in the gaps of an emulsion: phase-field patches.

    Break-up leaves small droplets in the films and Plateau borders between
    the large ones; each is put where the continuous phase leaves room for it.
    """
    free = ndimage.distance_transform_edt((conc < 0.3) & fluid)
    out = []
    for _ in range(n):
        r = rng.uniform(*radius)
        ys, xs = np.nonzero(free >= r + 1.0)
        if not len(ys):
            break
        k = rng.integers(len(ys))
        cy, cx = ys[k] + rng.uniform(-0.5, 0.5), xs[k] + rng.uniform(-0.5, 0.5)
        out.append(_disk_phi(cx, cy, r, conc.shape, width))
        y0, y1 = int(max(0, cy - 2 * r - 2)), int(cy + 2 * r + 3)
        x0, x1 = int(max(0, cx - 2 * r - 2)), int(cx + 2 * r + 3)
        free[y0:y1, x0:x1] = 0  # no two satellites on top of each other
    return out


def render(
    droplets,
    shape,
    rng,
    width=1.5,
    walls=None,
    levels=(20, 230, 110),
    noise=2.0,
    patches=(),
    n_satellites=0,
    camera=False,
):
    """uint8 image and (N, 4) boxes (x, y, w, h, px, edges at pixel borders) of visible droplets.

    ``patches``: extra droplets given as (x0, y0, phi) phase-field patches placed at column x0, row y0.
    The droplets are composed as in one phase field: their dispersed-phase
    fractions (1 + phi)/2 add up (clipped at 1), so the interfaces of pressed
    droplets overlap in the film; grey levels are linear in phi as in the
    solver's frames. ``n_satellites``: up to that many small droplets are
    then put in the gaps. ``camera``: the image in a random camera look
    (:func:`.appearance.camera_image`; ``levels`` and ``noise`` unused) instead.
    """
    h, w = shape
    bg, fg, wall = levels
    fluid = np.ones(shape, bool) if walls is None else ~walls
    conc = np.zeros(shape)
    patches = list(patches)
    for d in droplets:  # each droplet as a phase-field patch over its window, clipped to the image
        r = max(d.a, d.b) * 1.4 + 4
        x0, x1 = int(max(0, d.cx - r)), int(min(w, d.cx + r + 1))
        y0, y1 = int(max(0, d.cy - r)), int(min(h, d.cy + r + 1))
        if x0 < x1 and y0 < y1:
            yy, xx = np.mgrid[y0:y1, x0:x1].astype(float)
            patches.append((x0, y0, _droplet_phi(d, xx, yy, width)))

    def add(items):
        for x0, y0, phi in items:
            ph, pw = phi.shape
            x1, y1 = min(w, x0 + pw), min(h, y0 + ph)
            xa, ya = max(0, x0), max(0, y0)
            if xa < x1 and ya < y1:
                conc[ya:y1, xa:x1] += (1 + phi[ya - y0 : y1 - y0, xa - x0 : x1 - x0]) / 2

    add(patches)
    if n_satellites:
        add(satellites(conc, fluid, rng, n_satellites, width))
    np.clip(conc, 0, 1, out=conc)
    conc[~fluid] = 0
    phi = 2 * conc - 1
    if camera:
        return camera_image(conc, walls, rng), droplet_boxes(phi, fluid)
    img = bg + (fg - bg) * conc
    if walls is not None:
        img[walls] = wall
    img += rng.normal(0, noise, shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), droplet_boxes(phi, fluid)


def _random_droplet(rng, cx, cy, size, max_aspect):
    aspect = rng.uniform(1.0, max_aspect)
    a = size / 2 * np.sqrt(aspect)
    return Droplet(cx, cy, a, a / aspect, rng.uniform(0, np.pi), rng.normal(0, 0.03, 4), rng.uniform(0, 6.3, 4))


def paper_image(rng, shape=(450, 1040)):
    """The paper's recipe: 7 droplets of varying aspect ratio at random on a dark background."""
    h, w = shape
    drops = []
    while len(drops) < 7:
        size = rng.uniform(40, 110)
        cx, cy = rng.uniform(size, w - size), rng.uniform(size, h - size)
        if all(np.hypot(cx - d.cx, cy - d.cy) > size / 2 + max(d.a, d.b) + 4 for d in drops):
            drops.append(_random_droplet(rng, cx, cy, size, 2.5))
    levels = (rng.uniform(0, 30), rng.uniform(180, 255), 0)
    return render(drops, shape, rng, width=rng.uniform(0.8, 2.0), levels=levels, noise=rng.uniform(0, 3))


def emulsion_image(rng, shape=(256, 256), with_foam=False, camera=False):
    """Our default recipe (see the module docstring); ``with_foam``: 30 % of the tiles are foam tiles.

    ``camera``: drawn in a random camera look (vision.detect.appearance).
    """
    h, w = shape
    size = rng.uniform(20, 50)  # the frames: ~30 px (tapered) to ~45 px (simple)
    if with_foam:
        mode = rng.choice(["sparse", "dense", "train", "foam"], p=[0.25, 0.3, 0.15, 0.3])
        if mode == "foam":
            return foam_image(rng, shape, camera)
    else:
        mode = rng.choice(["sparse", "dense", "train"], p=[0.3, 0.5, 0.2])
    walls = None
    if rng.random() < 0.6:
        yy, xx = np.mgrid[0:h, 0:w]
        top = rng.uniform(-20, h * 0.3)
        bot = rng.uniform(h * 0.7, h + 20)
        slope = rng.uniform(-0.4, 0.4) if rng.random() < 0.5 else 0.0  # a tapered outline
        walls = (yy < top + slope * (xx - w / 2)) | (yy > bot - slope * (xx - w / 2))
    drops = []
    if mode == "dense":
        gap = rng.uniform(2.0, 5.0)
        pitch = size + gap
        for j, cy in enumerate(np.arange(-pitch, h + pitch, pitch * 0.866)):
            for cx in np.arange(-pitch + (pitch / 2) * (j % 2), w + pitch, pitch):
                if rng.random() < 0.93:
                    s = size * rng.uniform(0.9, 1.0)
                    d = _random_droplet(rng, cx + rng.normal(0, 0.8), cy + rng.normal(0, 0.8), s, 1.3)
                    # pressed, not overlapping: an overlap would join the two cores into one droplet
                    k = min(1.0, (pitch - 1.0) / (2.12 * d.a))
                    d.a, d.b = d.a * k, d.b * k
                    drops.append(d)
    else:
        n = rng.integers(1, 8) if mode == "sparse" else rng.integers(3, 9)
        for _ in range(60):
            if len(drops) >= n:
                break
            s = size * rng.uniform(0.8, 1.2)
            cx = rng.uniform(0, w)
            cy = rng.uniform(0, h) if mode == "sparse" else h / 2 + rng.normal(0, 8)
            if all(np.hypot(cx - d.cx, cy - d.cy) > s / 2 * 2.2 + max(d.a, d.b) for d in drops):
                drops.append(_random_droplet(rng, cx, cy, s, 3.0 if mode == "sparse" else 1.4))
    if walls is not None:
        yi = np.clip(np.array([int(d.cy) for d in drops]), 0, h - 1) if drops else np.array([], int)
        xi = np.clip(np.array([int(d.cx) for d in drops]), 0, w - 1) if drops else np.array([], int)
        drops = [d for d, y, x in zip(drops, yi, xi) if not walls[y, x]]
    bg = rng.uniform(5, 45)
    levels = (bg, rng.uniform(170, 250), rng.uniform(80, 140))
    n_sat = rng.integers(1, 9) if mode == "dense" and rng.random() < 0.5 else 0
    return render(
        drops,
        shape,
        rng,
        width=rng.uniform(0.8, 2.2),
        walls=walls,
        levels=levels,
        noise=rng.uniform(0.5, 4),
        n_satellites=n_sat,
        camera=camera,
    )


def foam_patches(rng, shape, pitch, squeeze, gap, width, corner=2.0, fill=1.05, angle=0.0, shear=0.0, bend=0.0):
    """Droplets of a squeezed foam: phase-field patches (x0, y0, phi) of Voronoi cells.

    Seeds on a hexagonal lattice of spacing ``pitch`` (px) compressed by ``squeeze``
    along x (stretched by 1/squeeze along y, area kept), jittered. Each cell's
    signed distance (px) is the smooth minimum (softness ``corner`` px, which
    rounds the corners like Plateau borders) of its distances to the
    perpendicular bisectors with its neighbours, less half the film
    ``gap``, capped by the squeezed circle of radius ``fill * pitch / 2`` (a
    loose packing gives round droplets, a tight one polygons); phi = tanh(d / width).

    The lattice lives in material coordinates; the image sees it rotated by
    ``angle`` (rad), sheared by ``shear`` and bent by a wave of amplitude
    ``bend`` px across it: oblique, slanted and banana-shaped droplets, as in
    a jammed emulsion flowing into a nozzle.
    """
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    c, sn = np.cos(angle), np.sin(angle)
    xr, yr = (xx - w / 2) * c + (yy - h / 2) * sn, -(xx - w / 2) * sn + (yy - h / 2) * c
    wave = 2 * np.pi / max(w, h) * rng.uniform(0.7, 1.5)
    V = yr + bend * np.sin(wave * xr + rng.uniform(0, 2 * np.pi))
    U = xr + shear * V
    sx, sy = pitch * squeeze, pitch * 0.866 / squeeze
    u0, v0 = U.min() - sx, V.min() - sy
    seeds = np.array(
        [
            (u0 + sx * (i + 0.5 * (j % 2)), v0 + sy * j)
            for j in np.arange(0, (V.max() - v0) / sy + 2)
            for i in np.arange(0, (U.max() - u0) / sx + 2)
        ]
    )
    seeds += rng.normal(0, 0.06 * min(sx, sy), seeds.shape)
    radius = fill * pitch / 2 * rng.uniform(0.95, 1.05, len(seeds))
    out = []
    for p, r in zip(seeds, radius):
        rx, ry = r * squeeze, r / squeeze  # the cap's semi-axes (px)
        near = (np.abs(U - p[0]) < rx + 3) & (np.abs(V - p[1]) < ry + 3)
        rows, cols = np.nonzero(near.any(1))[0], np.nonzero(near.any(0))[0]
        if not len(rows):
            continue
        win = np.s_[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
        du, dv = U[win] - p[0], V[win] - p[1]
        d2 = ((seeds - p) ** 2).sum(1)
        dist = [(r - np.hypot(du / rx, dv / ry) * r) * min(squeeze, 1 / squeeze) + gap / 2]
        for q in seeds[(d2 > 0) & (d2 < (1.3 * max(sx, sy)) ** 2)]:  # distance to the p|q bisector, + on p's side
            e = q - p
            le = np.hypot(*e)
            dist.append(le / 2 - (du * e[0] + dv * e[1]) / le)
        smooth = -corner * np.log(np.exp(-np.stack(dist) / corner).sum(0))
        out.append((int(cols[0]), int(rows[0]), interface_phi(gap / 2 - smooth, width)))
    return out


def foam_image(rng, shape=(256, 256), camera=False):
    """A squeezed, jammed emulsion: polygonal and elongated droplets separated by thin films, some debris."""
    pitch = rng.uniform(20, 50)
    squeeze = rng.choice([1.0, rng.uniform(0.35, 0.9), 1 / rng.uniform(0.5, 0.9)])
    squeeze = float(np.clip(squeeze, 12 / pitch, 0.866 * pitch / 12))  # no cell thinner than 12 px
    width = rng.uniform(0.8, 2.0)
    warped = rng.random() < 0.6
    patches = foam_patches(
        rng,
        shape,
        pitch,
        squeeze,
        rng.uniform(1.5, 4.5),
        width,
        rng.uniform(1.0, 3.0),
        fill=rng.uniform(0.9, 1.2),
        angle=rng.uniform(0, np.pi) if warped else 0.0,
        shear=rng.uniform(-0.5, 0.5) if warped else 0.0,
        bend=rng.uniform(0, 0.3) * pitch if warped else 0.0,
    )
    drops = []
    if rng.random() < 0.5:  # break-up debris: some cells replaced by a few small fragments
        holes = rng.random(len(patches)) < rng.uniform(0.05, 0.2)
        for x0, y0, phi in (q for q, hole in zip(patches, holes) if hole):
            cy, cx = y0 + phi.shape[0] / 2, x0 + phi.shape[1] / 2
            for _ in range(rng.integers(1, 4)):
                drops.append(
                    _random_droplet(
                        rng, cx + rng.normal(0, pitch / 5), cy + rng.normal(0, pitch / 5), rng.uniform(6, 16), 1.8
                    )
                )
        patches = [q for q, hole in zip(patches, holes) if not hole]
    bg = rng.uniform(5, 45)
    levels = (bg, rng.uniform(170, 250), rng.uniform(80, 140))
    walls = None
    if rng.random() < 0.5:  # a nozzle wall, straight or converging, at the top or bottom
        h, w = shape
        yy, xx = np.mgrid[0:h, 0:w]
        edge = rng.uniform(0.1, 0.4) * h + rng.uniform(-0.5, 0.5) * (xx - w / 2)
        walls = (yy < edge) if rng.random() < 0.5 else (yy > h - edge)
    n_sat = rng.integers(1, 9) if rng.random() < 0.5 else 0
    return render(
        drops,
        shape,
        rng,
        width=width,
        walls=walls,
        levels=levels,
        noise=rng.uniform(0.5, 4),
        patches=patches,
        n_satellites=n_sat,
        camera=camera,
    )


CAMERA_SHARE = 0.6  # of the camera recipe's tiles in a random look; the rest as the solver draws them
OPTICS_SHARE = 0.5  # of the optics recipe's tiles drawn by vision.detect.optics_scenes; the rest camera tiles


def make_image(recipe: str, rng):
    if recipe == "emulsion":
        return emulsion_image(rng)
    if recipe == "paper":
        return paper_image(rng)
    if recipe == "foam":
        return foam_image(rng)
    if recipe == "emulsion+foam":
        return emulsion_image(rng, with_foam=True)
    if recipe == "camera":
        return emulsion_image(rng, with_foam=True, camera=rng.random() < CAMERA_SHARE)
    if recipe == "optics":
        if rng.random() < OPTICS_SHARE:
            from .optics_scenes import random_scene  # OpenCV, loaded only for this recipe

            return random_scene(rng)
        return make_image("camera", rng)
    raise ValueError(f"unknown recipe {recipe!r}; choose one of {', '.join(RECIPES)}")

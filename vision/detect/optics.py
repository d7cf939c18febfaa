"""Droplets and bubbles as cameras show them: labelled renders of the looks real experiments have.

Each scene returns ``(image, boxes)``: a grey uint8 frame and the (N, 4)
boxes ``x, y, w, h`` (px, pixel centres at integers: vision.conventions)
of every droplet, bubble or foam cell in it. The looks follow the optics of
transmitted-light microscopy and shadowgraphy:

- :func:`packed_droplets`: a monolayer of droplets pressed together; light
  refracted away at each droplet's edge draws a dark rim round a light core,
  the continuous phase between them a shade darker; contents optional;
- :func:`foam`: a 2D foam, polygonal cells (a Voronoi tessellation of
  Poisson-disc seeds) walled by dark films thickening into Plateau borders;
- :func:`shadowgraph_bubbles`: backlit bubbles, dark discs with the bright
  spot the light passing straight through the centre makes; binarised or not;
- :func:`brightfield_particles`: a few particles, bright core in a dark
  refraction ring, on a mottled background;
- :func:`channel_droplets`: rimmed droplets in a channel between dark walls;
- :func:`texture`: a mottled background with dust and nothing else (hard
  negatives).

:func:`camera` adds what a camera adds: uneven light, defocus, sensor noise.
Sizes are diameters in px. Everything is drawn from the ``rng`` given.
"""

from __future__ import annotations

import cv2
import numpy as np


def _disc_boxes(centres, radii, shape=None) -> np.ndarray:
    """Boxes of discs; with ``shape`` (H, W), clipped to the frame, and discs less than half inside left out."""
    c, r = np.asarray(centres, float).reshape(-1, 2), np.asarray(radii, float).reshape(-1)
    if not len(r):
        return np.zeros((0, 4))
    x0, y0, x1, y1 = c[:, 0] - r, c[:, 1] - r, c[:, 0] + r, c[:, 1] + r
    if shape is not None:
        h, w = shape
        inside = (c[:, 0] > 0) & (c[:, 1] > 0) & (c[:, 0] < w - 1) & (c[:, 1] < h - 1)
        x0, y0 = np.maximum(x0, -0.5), np.maximum(y0, -0.5)
        x1, y1 = np.minimum(x1, w - 0.5), np.minimum(y1, h - 0.5)
        x0, y0, x1, y1 = x0[inside], y0[inside], x1[inside], y1[inside]
    return np.stack([x0, y0, x1 - x0, y1 - y0], 1)


def _poisson_disc(rng, shape, spacing, tries=30) -> np.ndarray:
    """(N, 2) x, y points at least ``spacing`` apart filling ``shape`` (dart throwing on a grid)."""
    h, w = shape
    n = int(3 * h * w / spacing**2) + 1
    cand = rng.uniform([0, 0], [w, h], size=(n * tries // 3, 2))
    cell = spacing / np.sqrt(2)
    grid = {}
    out = []
    for p in cand:
        gx, gy = int(p[0] // cell), int(p[1] // cell)
        near = (grid.get((gx + i, gy + j)) for i in range(-2, 3) for j in range(-2, 3))
        if all(q is None or np.hypot(*(p - q)) >= spacing for q in near):
            grid[(gx, gy)] = p
            out.append(p)
    return np.array(out).reshape(-1, 2)


def _mottle(rng, shape, scale, amplitude) -> np.ndarray:
    """Smooth random texture (float, zero mean, ~``amplitude``) at ~``scale`` px."""
    noise = rng.normal(size=shape).astype(np.float32)
    blurred = cv2.GaussianBlur(noise, (0, 0), scale)
    return blurred / (blurred.std() + 1e-6) * amplitude


def camera(rng, image: np.ndarray, noise=4.0, blur=0.8, vignette=0.25) -> np.ndarray:
    """A float image in grey levels as a camera records it: vignetted, defocused by ``blur`` px, noisy, uint8."""
    h, w = image.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    cx, cy = rng.uniform(0.3, 0.7) * w, rng.uniform(0.3, 0.7) * h
    light = 1.0 - vignette * ((xx - cx) ** 2 + (yy - cy) ** 2) / (w * w + h * h) * 2
    out = image.astype(np.float32) * light
    if blur:
        out = cv2.GaussianBlur(out, (0, 0), blur)
    out = out + rng.normal(0, noise, out.shape)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def packed_droplets(rng, shape=(320, 320), diameter=36.0, spread=0.08, rim=3.0, contents=0.2, spacing=1.02):
    """A monolayer of rimmed droplets (dark rim, light core), some holding cells (texture).

    ``spacing``: the least distance between centres in diameters (1.02: pressed together; 2: dilute).
    """
    h, w = shape
    centres = _poisson_disc(rng, shape, diameter * spacing)
    radii = diameter / 2 * (1 + spread * rng.standard_normal(len(centres))).clip(0.8, 1.2)
    img = np.full(shape, 150.0, np.float32)  # the continuous phase between the droplets
    for (x, y), r in zip(centres, radii):
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), int(round(r * 16)), 70.0, -1, cv2.LINE_AA, 4)
        core = 185.0 + rng.uniform(-10, 10)
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), int(round((r - rim) * 16)), core, -1, cv2.LINE_AA, 4)
        if rng.random() < contents:  # cells inside: dark specks
            for _ in range(int(r)):
                a, d = rng.uniform(0, 2 * np.pi), rng.uniform(0, max(0.0, r - rim - 2))
                cv2.circle(img, (int(x + d * np.cos(a)), int(y + d * np.sin(a))), 1, core - 60, -1)
    return camera(rng, img), _disc_boxes(centres, radii, shape)


def foam(rng, shape=(320, 320), cell=22.0, film=1.5, border=3.0):
    """A 2D foam: Voronoi cells of Poisson-disc seeds, bright, walled by dark films and Plateau borders."""
    h, w = shape
    seeds = _poisson_disc(rng, shape, cell)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    d = np.stack([np.hypot(xx - sx, yy - sy) for sx, sy in seeds])  # (N, H, W)
    order = np.argsort(d, axis=0)[:3]
    d1, d2, d3 = (np.take_along_axis(d, order[k : k + 1], 0)[0] for k in range(3))
    # a film where two cells meet (d2 - d1 small), a Plateau border where three do
    wall = np.clip(1.0 - (d2 - d1) / (2 * film), 0, 1)
    wall = np.maximum(wall, np.clip(1.0 - (d3 - d1) / (2 * border), 0, 1))
    img = 200.0 - 150.0 * wall
    owner = order[0]
    boxes = []
    for k in range(len(seeds)):
        ys, xs = np.nonzero((owner == k) & (wall < 0.5))
        if len(xs) < 0.3 * cell * cell:
            continue  # slivers of cells cut by the frame
        boxes.append((xs.min() - 0.5, ys.min() - 0.5, np.ptp(xs) + 1.0, np.ptp(ys) + 1.0))
    return camera(rng, img, vignette=0.15), np.array(boxes).reshape(-1, 4)


def shadowgraph_bubbles(rng, shape=(320, 320), diameter=30.0, n=25, binarised=False, spread=0.3):
    """Backlit bubbles: dark discs with a bright central spot, on white; thresholded when ``binarised``."""
    h, w = shape
    centres = _poisson_disc(rng, shape, diameter * 1.3)[:n]
    radii = diameter / 2 * (1 + spread * rng.uniform(-1, 1, len(centres)))
    img = np.full(shape, 230.0, np.float32)
    for (x, y), r in zip(centres, radii):
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), int(round(r * 16)), 40.0, -1, cv2.LINE_AA, 4)
        spot = max(1.0, r * rng.uniform(0.15, 0.35))
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), int(round(spot * 16)), 220.0, -1, cv2.LINE_AA, 4)
    out = camera(rng, img, noise=3.0, blur=1.0, vignette=0.1)
    if binarised:
        out = np.where(out > 135, 255, 0).astype(np.uint8)
    return out, _disc_boxes(centres, radii, shape)


def brightfield_particles(rng, shape=(320, 320), diameter=20.0, n=5, ring=3.0, centres=None, background=None):
    """A few particles, a bright core inside a dark refraction ring, on a mottled grey background.

    ``centres`` (N, 2) and ``background`` (a float image) given, the same
    scene with the particles moved: the frames of a video.
    """
    h, w = shape
    if centres is None:
        pad = diameter
        centres = _poisson_disc(rng, (h - 2 * pad, w - 2 * pad), diameter * 3)[:n] + pad
    img = (128.0 + _mottle(rng, shape, 6.0, 8.0)) if background is None else background.astype(np.float32).copy()
    r = diameter / 2
    for x, y in centres:
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), int(round(r * 16)), 60.0, -1, cv2.LINE_AA, 4)
        cv2.circle(
            img, (int(round(x * 16)), int(round(y * 16))), int(round((r - ring) * 16)), 200.0, -1, cv2.LINE_AA, 4
        )
    return camera(rng, img, noise=3.0, blur=1.0, vignette=0.1), _disc_boxes(centres, np.full(len(centres), r))


def mottled_background(rng, shape=(320, 320)) -> np.ndarray:
    """The mottled grey background of :func:`brightfield_particles` (float)."""
    return 128.0 + _mottle(rng, shape, 6.0, 8.0)


def channel_droplets(rng, shape=(200, 480), diameter=34.0, n=5, rim=3.0):
    """Rimmed droplets (dark rim, light core like the background) in a horizontal channel between dark walls."""
    h, w = shape
    top, bottom = h / 2 - diameter * 0.65, h / 2 + diameter * 0.65
    img = np.full(shape, 170.0, np.float32)
    img[int(top) - 2 : int(top) + 1] = 60.0
    img[int(bottom) : int(bottom) + 3] = 60.0
    xs = np.linspace(diameter, w - diameter, n) + rng.uniform(-3, 3, n)
    r = diameter / 2
    for x in xs:
        cv2.circle(img, (int(round(x * 16)), int(round(h / 2 * 16))), int(round(r * 16)), 50.0, -1, cv2.LINE_AA, 4)
        cv2.circle(
            img, (int(round(x * 16)), int(round(h / 2 * 16))), int(round((r - rim) * 16)), 185.0, -1, cv2.LINE_AA, 4
        )
    return camera(rng, img, noise=2.0), _disc_boxes(np.stack([xs, np.full(n, h / 2)], 1), np.full(n, r))


def texture(rng, shape=(320, 320), dust=4):
    """A mottled background with a few blurred dust specks and nothing to find."""
    img = 140.0 + _mottle(rng, shape, 8.0, 10.0) + _mottle(rng, shape, 2.0, 4.0)
    specks = np.zeros(shape, np.float32)
    for _ in range(dust):  # out of focus: far from the focal plane, as dust on a lens or a cover slip
        x, y = rng.uniform(20, shape[1] - 20), rng.uniform(20, shape[0] - 20)
        cv2.circle(specks, (int(x), int(y)), int(rng.uniform(8, 20)), 30.0, -1)
    img = img - cv2.GaussianBlur(specks, (0, 0), 6.0)
    return camera(rng, img, noise=3.0), np.zeros((0, 4))

"""Droplets as cameras see them: the image formed from a dispersed-phase fraction field.

The solver's frames (and the ``emulsion`` recipe) draw a droplet bright on a
dark background, linear in phi. Microscope videos come in other looks, and a
detector trained on one look finds nothing in another (inverted simple-channel
frames: median confidence 0.36, boxes 2.6x too large). :func:`camera_image`
draws the same droplets, with the same boxes, in a random look:

* polarity: bright droplets on dark, or dark on bright (brightfield);
* style: filled (grey level linear in the fraction, as fluorescence shows them)
  or rims (a dark or bright outline 0.7-3 px wide around a core near the
  background level, as brightfield shows a droplet's refracting interface);
* contrast: 25-200 grey levels between droplet and background;
* uneven illumination: a linear ramp and a broad spot, each up to +-35 %;
* optics and sensor: Gaussian blur (sigma 0-1.5 px), Gaussian noise
  (sigma 1-12 grey levels) and JPEG compression (quality 25-90).

Only the look changes: the labels stay those of the phase field.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image
from scipy import ndimage


def _illumination(shape, rng):
    """Multiplicative light field: 1 + a ramp + a broad spot (each up to +-35 %)."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    g = 1 + rng.uniform(-0.35, 0.35) * (xx / w - 0.5) + rng.uniform(-0.35, 0.35) * (yy / h - 0.5)
    cx, cy, s = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(0.3, 1.0) * max(h, w)
    return g + rng.uniform(-0.35, 0.35) * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * s * s))


def jpeg(img: np.ndarray, quality: int) -> np.ndarray:
    """A grey uint8 image as it comes back from JPEG compression at ``quality`` (1-95)."""
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="JPEG", quality=int(quality))
    buf.seek(0)
    return np.asarray(Image.open(buf).convert("L"))


def camera_image(conc: np.ndarray, walls: np.ndarray | None, rng) -> np.ndarray:
    """uint8 image of a dispersed-phase fraction field ``conc`` (0..1) in a random camera look.

    ``walls``: boolean mask of solid pixels (or None), drawn at a random grey level.
    """
    contrast = rng.uniform(25, 200)
    dark_droplets = rng.random() < 0.5
    bg = rng.uniform(contrast + 10, 245) if dark_droplets else rng.uniform(10, 245 - contrast)
    sign = -1.0 if dark_droplets else 1.0
    if rng.random() < 0.5:  # filled
        img = bg + sign * contrast * conc
    else:  # rims: the interface band (4 c (1 - c) peaks at phi = 0), widened by the optics
        ring = ndimage.gaussian_filter(4 * conc * (1 - conc), rng.uniform(0.7, 3.0))
        ring /= max(ring.max(), 1e-9)
        core = rng.uniform(-0.3, 0.3) * contrast
        img = bg + core * conc + sign * contrast * ring
    if walls is not None:
        img = np.where(walls, rng.uniform(0, 255), img)
    img = img * _illumination(conc.shape, rng)
    if rng.random() < 0.5:
        img = ndimage.gaussian_filter(img, rng.uniform(0.3, 1.5))
    img = img + rng.normal(0, rng.uniform(1, 12), conc.shape)
    img = np.clip(np.round(img), 0, 255).astype(np.uint8)
    return jpeg(img, rng.integers(25, 91)) if rng.random() < 0.4 else img

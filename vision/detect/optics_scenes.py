"""Random scenes of vision.detect.optics, for training a detector on the looks cameras have.

:func:`random_scene` draws one kind of scene (packed or dilute rimmed
droplets, a foam, backlit bubbles, binarised or not, brightfield particles,
droplets in a channel, or texture with nothing to find) with its parameters
drawn from ranges wider than the defaults benchmarks.real renders, then
what a camera and its user add: a gain and offset, sometimes the inverted
polarity (rims bright round a dark core: the other side of focus), JPEG,
and a burnt-in text strip (a hard negative: droplets under it are dropped
from the labels, as vision.detect.overlay leaves the strip out).

Diameters are 16-64 px: the pipelines resample a video so that its droplets
come to ~35 px (pipelines.scaling), and the size search looks at 0.125x
to 2.8x, so the network must see the neighbourhood of its own size, not
every size a camera records.
"""

from __future__ import annotations

import cv2
import numpy as np

from . import optics
from .appearance import jpeg

KINDS = ("packed", "dilute", "foam", "bubbles", "binarised", "particles", "channel", "texture")
WEIGHTS = (0.2, 0.12, 0.18, 0.1, 0.08, 0.12, 0.1, 0.1)


def _draw(kind: str, rng, shape):
    d = float(rng.uniform(16, 64))
    rim = min(float(rng.uniform(1.5, 5.0)), d / 6)  # a rim thinner than a third of the radius
    if kind == "packed":
        return optics.packed_droplets(
            rng, shape, diameter=d, spread=rng.uniform(0.02, 0.15), rim=rim, contents=rng.uniform(0, 0.6)
        )
    if kind == "dilute":
        return optics.packed_droplets(
            rng, shape, diameter=d, spread=rng.uniform(0.02, 0.3), rim=rim,
            contents=rng.uniform(0, 0.4), spacing=rng.uniform(1.3, 2.5),
        )  # fmt: skip
    if kind == "foam":
        cell = float(rng.uniform(16, 48))
        return optics.foam(rng, shape, cell=cell, film=rng.uniform(0.8, 2.5), border=rng.uniform(1.5, 5.0))
    if kind in ("bubbles", "binarised"):
        n = int(rng.integers(4, 40))
        return optics.shadowgraph_bubbles(
            rng, shape, diameter=d, n=n, binarised=kind == "binarised", spread=rng.uniform(0, 0.4)
        )
    if kind == "particles":
        return optics.brightfield_particles(
            rng, shape, diameter=min(d, 40.0), n=int(rng.integers(1, 12)), ring=rng.uniform(2.0, 5.0)
        )
    if kind == "channel":
        n = int(rng.integers(1, max(2, int(shape[1] / (1.3 * d)))))
        return optics.channel_droplets(rng, shape, diameter=min(d, shape[0] / 1.6), n=n, rim=rim)
    return optics.texture(rng, shape, dust=int(rng.integers(0, 8)))


def _text_strip(img: np.ndarray, boxes: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
    """Burn a camera's text strip into the top or bottom rows; drop the boxes whose centre it covers."""
    h, w = img.shape
    rows = int(rng.integers(12, 24))
    top = rng.random() < 0.5
    y0, y1 = (0, rows) if top else (h - rows, h)
    dark = rng.random() < 0.5
    img = img.copy()
    img[y0:y1] = 0 if dark else 255
    text = f"{rng.integers(0, 99):02d}:{rng.integers(0, 60):02d}:{rng.integers(0, 60):02d}.{rng.integers(0, 999):03d}"
    cv2.putText(img, text, (4, y1 - 4), cv2.FONT_HERSHEY_SIMPLEX, rows / 30, 255 if dark else 0, 1, cv2.LINE_AA)
    if len(boxes):
        cy = boxes[:, 1] + boxes[:, 3] / 2
        boxes = boxes[(cy < y0) | (cy >= y1)]
    return img, boxes


def random_scene(rng, shape=(256, 256)) -> tuple[np.ndarray, np.ndarray]:
    """One labelled scene: a uint8 grey image and its (N, 4) boxes ``x, y, w, h`` (px)."""
    kind = KINDS[rng.choice(len(KINDS), p=WEIGHTS)]
    img, boxes = _draw(kind, rng, shape)
    out = img.astype(np.float32)
    if kind != "binarised" and rng.random() < 0.25:
        out = 255.0 - out  # the other side of focus: bright rims, dark cores; bright films
    gain = rng.uniform(0.4, 1.2)
    out = (out - out.mean()) * gain + rng.uniform(70, 190)
    img = np.clip(np.round(out), 0, 255).astype(np.uint8)
    if rng.random() < 0.3:
        img = jpeg(img, rng.integers(30, 91))
    if rng.random() < 0.15:
        img, boxes = _text_strip(img, boxes, rng)
    return img, np.asarray(boxes, float).reshape(-1, 4)

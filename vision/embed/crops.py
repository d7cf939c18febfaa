"""Synthetic droplet crops with free identity labels, for the appearance embedder.

A droplet *identity* is a shape (radius, aspect, orientation, a few polar
harmonics of its outline), its grey levels and its neighbourhood (parts of
neighbouring droplets visible in the crop, as in a dense emulsion). A *view*
of an identity perturbs it the way consecutive frames do: a shift of about a
pixel, a few per cent of deformation, contrast and noise. Views of the same
identity are positives, of different identities negatives. Crops are
``CROP`` x ``CROP`` floats in [0, 1], the droplet's box (enlarged by
CONTEXT) filling the crop, like :func:`vision.embed.embedder.extract_crops` makes
them. Levels imitate the solver's frames (dark continuous phase, bright
droplets, ``lbm.render``'s mapping), without importing it.
"""

from __future__ import annotations

import numpy as np

from ..conventions import interface_phi

CROP = 32
CONTEXT = 1.3  # crop side = CONTEXT x box side


def _identity(rng):
    n_nb = rng.integers(0, 7)
    return {
        "aspect": rng.uniform(1.0, 2.2),
        "angle": rng.uniform(0, np.pi),
        "harm": rng.normal(0, 0.04, 4),
        "phase": rng.uniform(0, 2 * np.pi, 4),
        "fg": rng.uniform(0.7, 0.95),
        "bg": rng.uniform(0.03, 0.15),
        "width": rng.uniform(0.03, 0.08),
        "nb": [(rng.uniform(0, 2 * np.pi), rng.uniform(0.85, 1.15), rng.uniform(0.6, 1.3)) for _ in range(n_nb)],
    }


def _render(idn, rng, jitter: float):
    """One CROP x CROP view of an identity; jitter scales the frame-to-frame perturbation."""
    n = CROP
    c = (n - 1) / 2 + rng.normal(0, 0.8 * jitter, 2)
    yy, xx = np.mgrid[0:n, 0:n].astype(float)
    half = n / (2 * CONTEXT)  # the box half-side in crop pixels
    aspect = idn["aspect"] * (1 + rng.normal(0, 0.04 * jitter))
    angle = idn["angle"] + rng.normal(0, 0.05 * jitter)
    a, b = half, half / aspect
    dx, dy = xx - c[0], yy - c[1]
    u = dx * np.cos(angle) + dy * np.sin(angle)
    v = -dx * np.sin(angle) + dy * np.cos(angle)
    theta = np.arctan2(v, u)
    harm = idn["harm"] + rng.normal(0, 0.01 * jitter, 4)
    outline = 1 + sum(h * np.cos((k + 2) * theta + p) for k, (h, p) in enumerate(zip(harm, idn["phase"])))
    rho = np.sqrt((u / a) ** 2 + (v / b) ** 2) / outline
    width = idn["width"] * (1 + 0.1 * jitter * rng.normal())
    phi = interface_phi(rho - 1, width)
    for ang, dist, size in idn["nb"]:
        ang = ang + rng.normal(0, 0.05 * jitter)
        cx = c[0] + np.cos(ang) * (a + size * half) * dist
        cy = c[1] + np.sin(ang) * (b + size * half) * dist
        r = np.hypot(xx - cx, yy - cy) / (size * half)
        phi = np.maximum(phi, interface_phi(r - 1, width))
    fg = idn["fg"] * (1 + rng.normal(0, 0.05 * jitter))
    bg = idn["bg"] * (1 + rng.normal(0, 0.1 * jitter))
    img = bg + (fg - bg) * (phi + 1) / 2
    img += rng.normal(0, 0.02, img.shape)
    return np.clip(img, 0, 1).astype(np.float32)


def triplet_batch(rng, n_ids: int, views: int = 2, jitter: float = 1.0):
    """Crops (n_ids * views, CROP, CROP) and labels (n_ids * views,) of random identities."""
    ids = [_identity(rng) for _ in range(n_ids)]
    crops = np.stack([_render(idn, rng, jitter) for idn in ids for _ in range(views)])
    labels = np.repeat(np.arange(n_ids), views)
    return crops, labels

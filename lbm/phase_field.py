"""Analytic phase fields: the tanh interface profile of initial conditions and test shapes.

Across a flat interface the colour-gradient model's phase field relaxes to
phi = -tanh(d / width), d the signed distance from the interface (lu,
positive in the continuous phase, phi = -1 there; +1 inside a droplet). A
state started from that profile starts close to equilibrium.
"""

from __future__ import annotations

import numpy as np


def interface_phi(distance, width: float = 1.5) -> np.ndarray:
    """phi = -tanh(d / width) at signed distance d (lu, > 0 outside the droplet)."""
    return -np.tanh(distance / width)


def tanh_disks(shape, centres, radii, width=1.5) -> np.ndarray:
    """Phase field (ny, nx) of disks (centres (cx, cy), radii, lu): +1 inside, -1 outside.

    Each disk is evaluated within r + 8 lu of its centre (further out the
    profile is -1 to within 1e-4 for the default width).
    """
    ny, nx = shape
    phi = -np.ones(shape)
    for (cx, cy), r in zip(centres, radii):
        x0, x1 = int(max(0, cx - r - 8)), int(min(nx, cx + r + 9))
        y0, y1 = int(max(0, cy - r - 8)), int(min(ny, cy + r + 9))
        yy, xx = np.mgrid[y0:y1, x0:x1].astype(float)
        disk = interface_phi(np.hypot(xx - cx, yy - cy) - r, width)
        phi[y0:y1, x0:x1] = np.maximum(phi[y0:y1, x0:x1], disk)
    return phi


def tanh_ellipse(shape, cx, cy, a, b, angle=0.0, width=1.5) -> np.ndarray:
    """Phase field (ny, nx) of one ellipse (semi-axes a, b lu, rotated by ``angle`` rad).

    The signed distance is approximated by the radial scaling of the ellipse
    equation, (r - 1) sqrt(a b) with r = sqrt((u/a)^2 + (v/b)^2).
    """
    ny, nx = shape
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    c, s = np.cos(angle), np.sin(angle)
    u = (x - cx) * c + (y - cy) * s
    v = -(x - cx) * s + (y - cy) * c
    r = np.sqrt((u / a) ** 2 + (v / b) ** 2)
    return interface_phi((r - 1) * np.sqrt(a * b), width)

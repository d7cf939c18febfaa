"""Shared fixtures: small analytic phase fields."""
import numpy as np


def disk_phi(shape, centres, radius, width=2.0):
    """tanh droplets: phi = +1 inside the disks, -1 outside, interface width ``width`` lu."""
    ny, nx = shape
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    phi = -np.ones(shape)
    for cx, cy in centres:
        phi = np.maximum(phi, -np.tanh((np.hypot(x - cx, y - cy) - radius) / width))
    return phi

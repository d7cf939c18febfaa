"""What the test suites share: analytic phase fields built on the solver's tanh profile.

Every shape is ``lbm.phase_field``'s: phi = -tanh(d / width) at signed
distance d from the interface, +1 inside a droplet, -1 outside.
"""

import numpy as np

from lbm.phase_field import interface_phi, tanh_ellipse  # noqa: F401  (shared with the test modules)


def tiny_channel(frames=8):
    """A small simple channel (160 x 64, a droplet every 400 steps, a frame every 100) for run tests."""
    from lbm.scenarios import SimpleChannel

    return SimpleChannel.quick(
        nx=160,
        ny=64,
        nozzle_width=14,
        nozzle_length=10,
        pulse_on=200,
        pulse_period=400,
        steps_per_frame=100,
        frames=frames,
    )


def disk_phi(shape, centres, radius, width=2.0):
    """Disks of one radius (lu) over the whole domain (no window), interface width ``width`` lu."""
    ny, nx = shape
    y, x = np.mgrid[0:ny, 0:nx].astype(float)
    phi = -np.ones(shape)
    for cx, cy in centres:
        phi = np.maximum(phi, interface_phi(np.hypot(x - cx, y - cy) - radius, width))
    return phi


def disk_fraction(shape, cx, cy, radius, width=1.5):
    """Dispersed-phase fraction c = (1 + phi)/2 of one disk: what the frames' grey levels are linear in."""
    yy, xx = np.indices(shape, float)
    return (1 + interface_phi(np.hypot(xx - cx, yy - cy) - radius, width)) / 2

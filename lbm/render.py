"""Render the phase field as an 8-bit density frame.

Mapping (documented for the detector's synthetic training images):
continuous phase (phi = -1) -> 20, dispersed phase (phi = +1) -> 230,
linear in phi in between; walls -> 110, a level between the two that a
droplet never takes in the bulk.
"""

import numpy as np

CONTINUOUS_LEVEL = 20
DISPERSED_LEVEL = 230
WALL_LEVEL = 110


def render_frame(phi: np.ndarray, solid: np.ndarray | None = None) -> np.ndarray:
    """uint8 image (ny, nx): bright droplets on a dark background, walls mid-grey."""
    t = (np.clip(np.asarray(phi, np.float32), -1, 1) + 1) / 2
    img = CONTINUOUS_LEVEL + t * (DISPERSED_LEVEL - CONTINUOUS_LEVEL)
    if solid is not None:
        img[np.asarray(solid, bool)] = WALL_LEVEL
    return np.round(img).astype(np.uint8)

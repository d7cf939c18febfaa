"""Droplets from the phase field: exact centroids, boxes, shapes (the ground truth).

A droplet is a core, a connected component (4-connectivity) of
phi > CORE_PHI outside the walls, together with the phi > 0 nodes nearest to
it. For each one we report, in pixels (= lattice units, image order):

* cx, cy: mass-weighted sub-pixel centroid with weight (1 + phi)/2 over the
  component's nodes and the outer part of its diffuse interface (nodes within
  HALO px, each given to the nearest droplet);
* x, y, w, h: bounding box of its phi > 0 nodes, (x, y) top-left corner
  *edge* (a node at column i covers [i - 0.5, i + 0.5]), so w, h count nodes;
* area: number of phi > 0 nodes (px^2); diameter: 2 sqrt(area/pi);
* aspect: sqrt(lambda_max/lambda_min) of the weighted second-moment tensor
  (1 for a disk, a/b for an ellipse);
* cut: True if the droplet touches the domain's left or right edge (it is
  entering or leaving, its shape is partial).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

_FOUR = ndimage.generate_binary_structure(2, 1)
MIN_AREA = 20  # core nodes (D < 5 px, about the interface width): smaller cores are debris
CORE_PHI = 0.5  # phi above which a node is the core of a droplet
HALO = 4  # px of diffuse interface outside phi = 0 counted in a droplet's mass

TRUTH_DTYPE = np.dtype(
    [
        ("frame", "i4"),
        ("droplet_id", "i4"),
        ("cx", "f4"),
        ("cy", "f4"),
        ("x", "f4"),
        ("y", "f4"),
        ("w", "f4"),
        ("h", "f4"),
        ("area", "f4"),
        ("diameter", "f4"),
        ("aspect", "f4"),
        ("parent_id", "i4"),
        ("cut", "?"),
    ]
)


def label_droplets(phi: np.ndarray, solid: np.ndarray | None = None, min_area: int = MIN_AREA):
    """Label droplets; return (labels (ny, nx) int32 with 0 = none, table of properties).

    Cores smaller than ``min_area`` nodes are debris of a diffuse interface
    (for example where a droplet leaves through the outlet), not droplets,
    and are dropped.

    The table is a structured array with TRUTH_DTYPE fields; ``frame``,
    ``droplet_id`` and ``parent_id`` are left at -1 (identities are assigned
    by :class:`lbm.identity.IdentityTracker`).
    """
    phi = np.asarray(phi, dtype=np.float64)
    fluid = np.ones(phi.shape, bool) if solid is None else ~np.asarray(solid, bool)
    # Droplets are told apart by their cores (phi > CORE_PHI): two droplets
    # pressed against each other keep a film whose phi may creep above 0
    # where it is thinner than the interface, which would join them in a
    # plain phi > 0 labelling and make identities flicker. Each phi > 0 node
    # belongs to the nearest core.
    cores, n = ndimage.label((phi > CORE_PHI) & fluid, structure=_FOUR)
    if n and min_area > 1:
        sizes = np.bincount(cores.ravel(), minlength=n + 1)
        keep = sizes >= min_area
        keep[0] = False
        remap = np.zeros(n + 1, np.int32)
        remap[keep] = np.arange(1, keep.sum() + 1)
        cores, n = remap[cores], int(keep.sum())
    inside = (phi > 0) & fluid
    if n:
        _, (iy, ix) = ndimage.distance_transform_edt(cores == 0, return_indices=True)
        labels = np.where(inside, cores[iy, ix], 0)
        inside = labels > 0
    else:
        labels = np.zeros(phi.shape, np.int32)
    labels = labels.astype(np.int32)
    table = np.zeros(n, TRUTH_DTYPE)
    table["frame"] = table["droplet_id"] = table["parent_id"] = -1
    if n == 0:
        return labels, table
    ny, nx = phi.shape
    idx = np.arange(1, n + 1)
    # The droplet's dispersed mass includes the outer half of its diffuse
    # interface (phi < 0): each node within HALO px of a droplet is given to the
    # nearest one, so the weight (1 + phi)/2 fades smoothly to 0 instead of
    # being cut at phi = 0 (a cut biases sub-pixel centroids by ~0.05 px).
    dist, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
    owner = np.where(dist <= HALO, labels[iy, ix], 0)
    if solid is not None:
        owner[np.asarray(solid, bool)] = 0
    wgt = np.clip((1.0 + phi) / 2.0, 0.0, 1.0)
    yy, xx = np.mgrid[0:ny, 0:nx]
    m = ndimage.sum(wgt, owner, idx)
    cx = ndimage.sum(wgt * xx, owner, idx) / m
    cy = ndimage.sum(wgt * yy, owner, idx) / m
    sxx = ndimage.sum(wgt * xx * xx, owner, idx) / m - cx * cx
    syy = ndimage.sum(wgt * yy * yy, owner, idx) / m - cy * cy
    sxy = ndimage.sum(wgt * xx * yy, owner, idx) / m - cx * cy
    # eigenvalues of [[sxx, sxy], [sxy, syy]]; a single node has zero moments
    tr, det = sxx + syy, sxx * syy - sxy * sxy
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
    lmax, lmin = tr / 2 + disc, np.maximum(tr / 2 - disc, 1e-12)
    area = ndimage.sum(inside, labels, idx)
    for k, sl in enumerate(ndimage.find_objects(labels)):
        ys, xs = sl
        table["x"][k], table["y"][k] = xs.start - 0.5, ys.start - 0.5
        table["w"][k], table["h"][k] = xs.stop - xs.start, ys.stop - ys.start
        table["cut"][k] = xs.start == 0 or xs.stop == nx
    table["cx"], table["cy"] = cx, cy
    table["area"] = area
    table["diameter"] = 2 * np.sqrt(area / np.pi)
    table["aspect"] = np.sqrt(np.maximum(lmax, 1e-12) / lmin)
    return labels, table

"""The dispersed phase's velocity on a coarse grid, per frame: what a tracked velocity field is scored against.

A frames file keeps no velocity field (a frame would cost two float
planes); what a comparison with droplet tracks needs is, per frame and per
square bin of BIN_PX lattice nodes, the number of nodes of uncut droplets
and the sums of their velocity components (lu/ts). The mean over any set of
frames and any coarser grid (whole bins pooled) follows exactly from the
sums. The nodes counted are those :func:`lbm.droplets.label_droplets` gives
to a droplet the domain's edge does not cut: a droplet entering at an inlet
or leaving through an outlet is partly outside, and so is its track's box.
"""

from __future__ import annotations

import numpy as np

#: side of a velocity bin (lattice nodes = frame pixels)
BIN_PX = 25


def grid_shape(shape, bin_px: int = BIN_PX) -> tuple[int, int]:
    """(rows, columns) of bins over a (ny, nx) domain; the last bins of a row or column may be partial."""
    ny, nx = shape
    return -(-ny // bin_px), -(-nx // bin_px)


def binned_sums(labels, table, ux, uy, bin_px: int = BIN_PX) -> np.ndarray:
    """(3, rows, columns) float32: node count, sum of ux, sum of uy (lu/ts) of uncut droplets' nodes per bin.

    ``labels``, ``table``: lbm.droplets.label_droplets's (labels 1..n are the table's rows, ``cut`` marks
    droplets the domain's edge cuts); ``ux``, ``uy``: (ny, nx) velocity, lu/ts.
    """
    labels = np.asarray(labels)
    rows, cols = grid_shape(labels.shape, bin_px)
    out = np.zeros((3, rows, cols), np.float64)
    whole = np.concatenate([[False], ~np.asarray(table["cut"], bool)])
    iy, ix = np.nonzero(whole[labels])
    if len(iy):
        b = (iy // bin_px) * cols + ix // bin_px
        for k, weight in enumerate((None, np.asarray(ux)[iy, ix], np.asarray(uy)[iy, ix])):
            out[k] = np.bincount(b, weights=weight, minlength=rows * cols).reshape(rows, cols)
    return out.astype(np.float32)

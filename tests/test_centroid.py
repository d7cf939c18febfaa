"""Droplet centroids measured in the image inside detection boxes (vision.track.centroid)."""

import numpy as np
from conftest import disk_fraction

from vision.track.centroid import droplet_centroids, phase_levels


def _frame(conc):
    """A frame as the solver renders it: grey linear in the dispersed fraction (20 .. 230)."""
    return np.round(20 + 210 * conc).astype(np.uint8)


def _box(conc):
    ys, xs = np.nonzero(conc > 0.5)
    return np.array([[xs.min() - 0.5, ys.min() - 0.5, xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]])


def test_a_crescent_gets_its_centre_of_mass_not_its_box_centre():
    shape = (80, 120)
    crescent = np.clip(disk_fraction(shape, 50, 40, 20) - disk_fraction(shape, 62, 40, 17), 0, 1)
    box = _box(crescent)
    yy, xx = np.indices(shape)
    exact = np.array([(crescent * xx).sum(), (crescent * yy).sum()]) / crescent.sum()
    got = droplet_centroids(_frame(crescent), box)[0]
    box_centre = box[0, :2] + box[0, 2:] / 2
    assert np.hypot(*(box_centre - exact)) > 1.5  # the box centre is off by pixels
    assert np.hypot(*(got - exact)) < 0.25


def test_a_neighbours_corner_inside_the_box_is_ignored():
    shape = (80, 120)
    a, b = disk_fraction(shape, 40, 40, 15), disk_fraction(shape, 75, 58, 15)
    box = _box(a)
    box[0, 2:] += 12  # a sloppy box that takes in a corner of the neighbour
    got = droplet_centroids(_frame(np.clip(a + b, 0, 1)), box)[0]
    assert np.hypot(got[0] - 40, got[1] - 40) < 0.1


def test_no_droplet_in_the_box_keeps_the_box_centre_and_levels_come_from_the_histogram():
    img = _frame(disk_fraction((64, 64), 20, 20, 8))
    got = droplet_centroids(img, np.array([[40.0, 40.0, 10.0, 10.0]]))
    assert got.tolist() == [[45.0, 45.0]]
    lo, hi = phase_levels(img)
    assert lo == 20 and hi == 230
    assert droplet_centroids(img, np.zeros((0, 4))).shape == (0, 2)


def test_dark_droplets_are_read_from_the_inverted_grey_levels():
    shape = (80, 120)
    crescent = np.clip(disk_fraction(shape, 50, 40, 20) - disk_fraction(shape, 62, 40, 17), 0, 1)
    box, dark = _box(crescent), 255 - _frame(crescent)
    box_centre = box[0, :2] + box[0, 2:] / 2
    np.testing.assert_array_equal(droplet_centroids(dark, box)[0], box_centre)  # read as bright: nothing found
    np.testing.assert_allclose(droplet_centroids(dark, box, dark=True), droplet_centroids(_frame(crescent), box))

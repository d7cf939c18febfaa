"""Droplet centroids measured in the image inside detection boxes (vision.track.centroid)."""

import numpy as np
from conftest import disk_fraction
from scipy import ndimage

from vision.track.centroid import MeasuredDroplets, droplet_boxes, droplet_centroids, phase_levels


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


def _pressed_pair(shape=(90, 140), width=2.5):
    """Two droplets pressed together: the film between them is thinner than the interface."""
    from conftest import disk_phi

    phi = np.maximum(disk_phi(shape, [(50.3, 44.6)], 18.0, width), disk_phi(shape, [(85.0, 46.1)], 17.0, width))
    return phi, np.round(20 + 210 * (np.clip(phi, -1, 1) + 1) / 2).astype(np.uint8)


def test_measured_droplets_are_the_solvers_ground_truth_of_a_pressed_pair():
    from lbm.droplets import label_droplets

    phi, frame = _pressed_pair()
    _, truth = label_droplets(phi)
    assert len(truth) == 2 and ndimage.label(phi > 0)[1] == 1  # one phi > 0 region: the film does not part them
    m = MeasuredDroplets(frame)
    order = np.argsort(m.boxes[:, 0])
    exact = np.stack([truth["x"], truth["y"], truth["w"], truth["h"]], 1)
    np.testing.assert_array_equal(m.boxes[order], exact[np.argsort(truth["x"])])
    # centroids: the grey levels are quantised to 1/210 of c and the halo is grown in 4-neighbour
    # steps (the labeller: Euclidean, 4 px), which moves the pressed side's centroid by < 0.1 px
    exact_c = np.stack([truth["cx"], truth["cy"]], 1)[np.argsort(truth["x"])]
    np.testing.assert_allclose(m.centroids[order], exact_c, atol=0.1)


def test_detections_take_the_measured_box_of_their_droplet_and_only_one_takes_it():
    phi, frame = _pressed_pair()
    m = MeasuredDroplets(frame)
    left = m.boxes[np.argmin(m.boxes[:, 0])]
    sloppy = left + [-2.0, 3.0, 5.0, -4.0]  # IoU with the droplet's box ~0.8
    twin = left + [4.0, 4.0, -6.0, -6.0]  # a second detection of the same droplet, worse (IoU ~0.7)
    empty = np.array([110.0, 70.0, 12.0, 12.0])  # no droplet there
    got = droplet_boxes(frame, np.array([sloppy, twin, empty]))
    np.testing.assert_array_equal(got[0], left)
    np.testing.assert_array_equal(got[1:], [twin, empty])
    # the centroid of a matched box is the measured droplet's, also for dark droplets
    np.testing.assert_allclose(
        droplet_centroids(255 - frame, got[:1], dark=True),
        m.centroids[[np.argmin(m.boxes[:, 0])]],
    )
    assert droplet_boxes(frame, np.zeros((0, 4))).shape == (0, 4)
    assert MeasuredDroplets(np.full((40, 40), 20, np.uint8)).boxes.shape == (0, 4)

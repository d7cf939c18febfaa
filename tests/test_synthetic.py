"""Synthetic training images: deterministic, labels on the droplets, Darknet layout."""

import numpy as np
from conftest import disk_fraction

from vision.conventions import yolo_labels
from vision.detect.dataset import read_split, write_dataset
from vision.detect.synthetic import make_image, paper_image


def test_same_seed_same_image():
    a, ba = make_image("emulsion", np.random.default_rng([3, 7]))
    b, bb = make_image("emulsion", np.random.default_rng([3, 7]))
    assert np.array_equal(a, b) and np.array_equal(ba, bb)


def test_boxes_frame_bright_droplets():
    for k in range(10):
        img, boxes = make_image("emulsion", np.random.default_rng([0, k]))
        h, w = img.shape
        for x, y, bw, bh in boxes:
            cx, cy = int(x + bw / 2), int(y + bh / 2)
            if 0 <= cx < w and 0 <= cy < h and bw > 8 and bh > 8:
                # the box centre of a convex-ish droplet is inside it: brighter than the background
                assert img[cy, cx] > np.percentile(img, 5) + 60


def test_paper_recipe_has_seven_droplets_on_1040x450():
    img, boxes = paper_image(np.random.default_rng(0))
    assert img.shape == (450, 1040) and len(boxes) == 7


def test_yolo_labels_are_normalised_and_clipped():
    rows = yolo_labels(np.array([[-10.5, 4.5, 20, 10], [90.5, 90.5, 30, 30]]), (100, 100))
    assert rows.shape == (2, 5)
    assert np.all(rows[:, 1:] >= 0) and np.all(rows[:, 1:] <= 1)
    assert rows[0, 1] == np.float64((-0.5 + 9.5) / 2 + 0.5) / 100


def test_darknet_layout_round_trip(tmp_path):
    write_dataset(tmp_path, 40, progress=False)
    for name in ("train.txt", "valid.txt", "obj.names", "obj.data"):
        assert (tmp_path / name).exists()
    images, boxes = read_split(tmp_path, "valid")
    assert len(images) == 2  # 5 % held out
    tr, _ = read_split(tmp_path, "train")
    assert len(tr) == 38


def test_foam_cells_are_separate_droplets_with_one_box_each():
    from scipy import ndimage

    from vision.detect.synthetic import foam_patches, render

    for k, squeeze in enumerate((1.0, 0.4, 2.0, 0.7)):
        rng = np.random.default_rng([1, k])
        img, boxes = render([], (256, 256), rng, patches=foam_patches(rng, (256, 256), 32, squeeze, 2.0, 1.2))
        bright = img > (img.min() + img.max()) / 2
        labels, n = ndimage.label(bright)
        # each cell is one bright blob cut off from its neighbours by a dark film
        inner = [b for b in boxes if b[0] > 2 and b[1] > 2 and b[0] + b[2] < 253 and b[1] + b[3] < 253]
        assert len(inner) >= 3
        for x, y, bw, bh in inner:
            cx, cy = int(x + bw / 2), int(y + bh / 2)
            blob = labels == labels[cy, cx]
            ys, xs = np.nonzero(blob)
            assert labels[cy, cx] > 0
            assert xs.min() >= x - 1 and xs.max() <= x + bw + 1 and ys.min() >= y - 1 and ys.max() <= y + bh + 1


def test_random_crop_clips_boxes_and_keeps_whole_ones():
    from vision.detect.training.train import random_crop

    img = np.zeros((450, 1040), np.uint8)
    # a 40x20 box centred at (520, 225), normalised cxcywh
    boxes = np.array([[520 / 1040, 225 / 450, 40 / 1040, 20 / 450]])
    for k in range(20):
        crop, out = random_crop(img, boxes, 256, np.random.default_rng(k))
        assert crop.shape == (256, 256)
        assert np.all(out >= 0) and np.all(out <= 1)
        if len(out):
            w, h = out[0, 2] * 256, out[0, 3] * 256
            assert w * h >= 0.4 * 40 * 20 - 1e-6 and w <= 40 + 1e-6 and h <= 20 + 1e-6
    crop, out = random_crop(img[:256, :256], boxes[:0], 256, np.random.default_rng(0))
    assert crop.shape == (256, 256) and len(out) == 0


def _pressed_pair(gap, radius=15.0, width=1.5, shape=(48, 96)):
    """Phase field of two disks whose interfaces are gap px apart, composed as one field."""
    conc = np.zeros(shape)
    for cx in (48 - radius - gap / 2, 48 + radius + gap / 2):
        conc += disk_fraction(shape, cx, 24, radius, width)
    return 2 * np.clip(conc, 0, 1) - 1


def test_synthetic_labels_follow_the_solvers_ground_truth_rule():
    from lbm.droplets import label_droplets
    from vision.detect.synthetic import droplet_boxes

    rng = np.random.default_rng(4)
    for gap in (1.0, 1.5, 4.0):
        phi = _pressed_pair(gap)
        phi[rng.integers(0, 48, 3), rng.integers(0, 96, 3)] = 0.9  # specks: cores below the minimum size
        fluid = np.ones(phi.shape, bool)
        fluid[:, :3] = False
        _, table = label_droplets(phi, ~fluid)
        expected = np.stack([table["x"], table["y"], table["w"], table["h"]], 1)
        got = droplet_boxes(phi, fluid)
        assert got.shape == (2, 4)
        np.testing.assert_array_equal(got[np.argsort(got[:, 0])], expected[np.argsort(expected[:, 0])])


def test_pressed_droplets_share_a_film_thinner_than_the_interface():
    from vision.detect.synthetic import Droplet, render

    def pair(gap):
        drops = [Droplet(48 + s * (15 + gap / 2), 24, 15, 15, 0.0, np.zeros(4), np.zeros(4)) for s in (-1, 1)]
        _, boxes = render(drops, (48, 96), np.random.default_rng(0), width=1.5, noise=0.0)
        return boxes[np.argsort(boxes[:, 0])]

    thin = pair(1.0)  # film phi > 0: the two boxes meet in it, as the solver's would
    assert len(thin) == 2 and thin[0, 0] + thin[0, 2] == thin[1, 0]
    wide = pair(6.0)  # a real film of continuous phase between them
    assert len(wide) == 2 and wide[1, 0] - (wide[0, 0] + wide[0, 2]) >= 4


def test_satellites_sit_in_the_gaps_and_small_ones_are_not_droplets():
    from vision.detect.synthetic import satellites

    conc = np.zeros((64, 64))
    conc[:, :20] = 1.0  # a large droplet on the left
    fluid = np.ones_like(conc, bool)
    patches = satellites(conc, fluid, np.random.default_rng(0), 5, 1.0, radius=(3.0, 4.0))
    assert 1 <= len(patches) <= 5
    for x0, _, phi in patches:
        _, xs = np.nonzero(phi > 0)
        assert xs.min() + x0 >= 20  # clear of the large droplet
    from vision.detect.synthetic import _disk_phi, droplet_boxes

    for r, n in ((1.5, 0), (4.0, 1)):  # a core of < 20 nodes is debris, as in the solver
        x0, y0, phi = _disk_phi(16.0, 16.0, r, (32, 32), 1.0)
        full = -np.ones((32, 32))
        full[y0 : y0 + phi.shape[0], x0 : x0 + phi.shape[1]] = phi
        assert len(droplet_boxes(full, np.ones((32, 32), bool))) == n

"""Synthetic training images: deterministic, labels on the droplets, Darknet layout."""
import numpy as np

from vision.dataset import read_split, write_dataset
from vision.synthetic import make_image, paper_image, yolo_labels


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

    from vision.synthetic import foam_patches, render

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
    from vision.train import random_crop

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

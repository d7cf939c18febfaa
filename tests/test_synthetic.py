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

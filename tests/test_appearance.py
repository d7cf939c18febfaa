"""Droplets in a random camera look (vision.detect.appearance): only the look changes, never the labels."""

import numpy as np
from conftest import disk_fraction

from vision.detect.appearance import camera_image
from vision.detect.synthetic import CAMERA_SHARE, Droplet, make_image, render


def _contrast(img, inside):
    """Mean grey level inside the droplet minus outside (sign: the polarity)."""
    return img[inside].mean() - img[~inside].mean()


def test_camera_looks_cover_both_polarities_rims_and_keep_the_droplet_visible():
    conc = disk_fraction((96, 96), 48.0, 48.0, 18.0)
    inside = conc > 0.5
    ring = (conc > 0.05) & (conc < 0.95)
    signs, rim_looks = [], 0
    for seed in range(60):
        img = camera_image(conc, None, np.random.default_rng(seed))
        assert img.dtype == np.uint8 and img.shape == conc.shape
        core, band = _contrast(img, inside), img[ring].mean() - img[conc < 0.01].mean()
        assert max(abs(core), abs(band)) > 8, seed  # the droplet is visible in every look
        signs.append(np.sign(core if abs(core) > abs(band) else band))
        rim_looks += abs(band) > 2 * abs(core)  # the outline stands out more than the core: a rim
    assert 15 <= signs.count(-1.0) <= 45  # dark and bright droplets, about half each
    assert rim_looks >= 10


def test_the_camera_look_keeps_the_phase_fields_boxes():
    drops = [
        Droplet(60, 50, 20, 14, 0.3, np.zeros(4), np.zeros(4)),
        Droplet(150, 70, 16, 16, 0, np.zeros(4), np.zeros(4)),
    ]
    walls = np.zeros((128, 224), bool)
    walls[:12] = True
    _, native = render(drops, (128, 224), np.random.default_rng(0), walls=walls)
    for seed in range(5):
        img, boxes = render(drops, (128, 224), np.random.default_rng(seed), walls=walls, camera=True)
        np.testing.assert_array_equal(boxes, native)
        assert img.shape == (128, 224)


def test_the_camera_recipe_is_deterministic_and_mixes_looks():
    a, ba = make_image("camera", np.random.default_rng([3, 7]))
    b, bb = make_image("camera", np.random.default_rng([3, 7]))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ba, bb)
    # each tile draws its look first: 60 % camera looks, the rest exactly the emulsion+foam tile of the same stream
    looks = 0
    for k in range(40):
        rng = np.random.default_rng([0, k])
        camera = rng.random() < CAMERA_SHARE
        looks += camera
        if not camera:
            np.testing.assert_array_equal(
                make_image("camera", np.random.default_rng([0, k]))[0], make_image("emulsion+foam", rng)[0]
            )
    assert 16 <= looks <= 32

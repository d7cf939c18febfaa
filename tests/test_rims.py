"""vision.detect.rims: the native network's core boxes grown to the rim, a shared rim split, dark discs left."""

import cv2
import numpy as np

from vision.detect.rims import grown_through_rims


def _scene(centres, r=15, rim=3, core=185.0, rim_grey=60.0, background=150.0):
    img = np.full((120, 200), background, np.float32)
    for x, y in centres:
        cv2.circle(img, (int(x * 16), int(y * 16)), int(r * 16), rim_grey, -1, cv2.LINE_AA, 4)
        cv2.circle(img, (int(x * 16), int(y * 16)), int((r - rim) * 16), core, -1, cv2.LINE_AA, 4)
    noise = np.random.default_rng(0).normal(0, 2, img.shape)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 0.8) + noise, 0, 255).astype(np.uint8)


def _core_box(x, y, r):
    return [x - r, y - r, 2 * r, 2 * r, 0.9]


def test_a_rimmed_droplets_core_box_grows_to_its_rims_outer_edge():
    grey = _scene([(60, 60)])
    got = grown_through_rims(grey, np.array([_core_box(60, 60, 12)]))  # the light core: 24 px of 30
    # to the rim's outer edge, where the blurred step is half done: 30 px, within a pixel a side
    assert np.all((got[0, 2:4] >= 29.0) & (got[0, 2:4] <= 32.5)), got
    np.testing.assert_allclose(got[0, :2] + got[0, 2:4] / 2, 60.0, atol=0.75)


def test_two_pressed_droplets_split_the_rims_between_them():
    grey = _scene([(60, 60), (90, 60)])  # touching: their rims make one dark band 6 px wide
    got = grown_through_rims(grey, np.array([_core_box(60, 60, 12), _core_box(90, 60, 12)]))
    assert abs((got[0, 0] + got[0, 2]) - 75.0) <= 1.0 and abs(got[1, 0] - 75.0) <= 1.0  # they meet at the contact
    assert got[0, 0] + got[0, 2] <= got[1, 0] + 0.5  # and do not overlap
    assert np.all((got[:, 3] >= 29.0) & (got[:, 3] <= 32.5))  # the free sides reach the rims' edges


def test_a_dark_disc_and_a_droplet_without_a_rim_keep_their_boxes():
    bubble = _scene([(60, 60)], rim=15, rim_grey=40.0, background=230.0)  # a dark disc on white
    plain = _scene([(60, 60)], rim=0, core=200.0, background=60.0)  # the solver's look: no rim
    for grey, box in ((bubble, _core_box(60, 60, 15)), (plain, _core_box(60, 60, 15))):
        np.testing.assert_array_equal(grown_through_rims(grey, np.array([box])), np.array([box]))

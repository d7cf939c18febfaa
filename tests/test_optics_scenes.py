"""The optics recipe's scenes: every kind drawn, deterministic, labels inside the frame and off the text strip."""

import numpy as np

from vision.detect import optics_scenes
from vision.detect.synthetic import make_image


def test_every_kind_is_drawn_with_boxes_inside_the_frame():
    seen = set()
    for k in range(120):
        rng = np.random.default_rng([11, k])
        first = np.random.default_rng([11, k]).choice(len(optics_scenes.KINDS), p=optics_scenes.WEIGHTS)
        kind = optics_scenes.KINDS[first]  # random_scene's first draw
        img, boxes = optics_scenes.random_scene(rng)
        seen.add(kind)
        assert img.dtype == np.uint8 and img.shape == (256, 256)
        assert img.std() > 2, kind  # a scene, not a flat frame
        if len(boxes):
            assert (boxes[:, :2] >= -0.5).all() and (boxes[:, 0] + boxes[:, 2] <= 256.5).all()
            assert (boxes[:, 1] + boxes[:, 3] <= 256.5).all() and (boxes[:, 2:] > 4).all()
        if kind == "texture":
            assert len(boxes) == 0  # the hard negatives have nothing to find
    assert seen == set(optics_scenes.KINDS)


def test_the_text_strip_hides_the_droplets_under_it():
    rng = np.random.default_rng(3)
    img = np.full((100, 100), 128, np.uint8)
    boxes = np.array([[10.0, 2, 8, 8], [40, 50, 10, 10], [70, 92, 6, 6]])  # centres at y 6, 55, 95
    out, kept = optics_scenes._text_strip(img, boxes, rng)
    strip = np.nonzero((out != 128).all(1))[0]  # the rows the strip covers
    assert len(strip) >= 12 and (strip[0] == 0 or strip[-1] == 99)
    centres = kept[:, 1] + kept[:, 3] / 2
    assert not np.isin(np.floor(centres).astype(int), strip).any()
    assert len(kept) == 2 and [40.0, 50, 10, 10] in kept.tolist()


def test_the_optics_recipe_is_deterministic_and_keeps_the_solvers_look():
    a, b = make_image("optics", np.random.default_rng([4, 7])), make_image("optics", np.random.default_rng([4, 7]))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    # half its tiles are the camera recipe's, 40 % of those as the solver draws them: dark background, bright droplets
    dark = sum(np.median(make_image("optics", np.random.default_rng([4, k]))[0]) < 40 for k in range(60))
    assert 4 <= dark <= 25

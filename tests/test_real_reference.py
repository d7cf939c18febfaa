"""The real images' references: the template pass finds an image's look-alike droplets, not faint patches."""

import numpy as np


def _disc_image(centres, contrast, shape=(120, 160), r=8):
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    img = np.full(shape, 180.0)
    for (cx, cy), c in zip(centres, contrast):
        rho = np.hypot(xx - cx, yy - cy)
        img -= c * ((rho <= r) & (rho > r - 3))  # a dark rim round a light core
    return np.clip(img + np.random.default_rng(3).normal(0, 2, shape), 0, 255).astype(np.uint8)


def test_template_matching_finds_every_look_alike_and_no_faint_patch():
    from benchmarks.real_reference import RIM, circles

    strong = [(20, 20), (60, 30), (100, 25), (140, 60), (30, 90), (3, 60)]  # the last cut by the left edge
    img = _disc_image(strong + [(90, 90)], [90] * 6 + [15])  # the faint one: same shape, a sixth of the contrast
    found = circles(img, [("template", (60 - 10, 30 - 10, 21, 21), 0.5)])
    assert len(found) == len(strong)
    for cx, cy in strong:
        assert np.min(np.hypot(found[:, 0] - cx, found[:, 1] - cy)) <= 1.0
    assert np.allclose(found[:, 2] + RIM, 21 / 2)  # the reference box is the template's

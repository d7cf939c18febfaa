"""Droplet scale (vision.detect.scale): boxes mapped back from resampled frames, sizes at any magnification."""

import numpy as np
import pytest

from vision.conventions import iou_matrix
from vision.detect.detector import Detector
from vision.detect.scale import (
    ScaledDetector,
    boxes_to_input,
    detectable,
    detector_scale,
    estimate_droplet_size,
    resample,
)
from vision.detect.synthetic import Droplet, render


def _scene(seed=0, shape=(192, 320)):
    """Six round droplets 36 px across, bright on dark as in the solver's frames."""
    drops = [
        Droplet(50 + 110 * i, 50 + 90 * j, 18, 18, 0.0, np.zeros(4), np.zeros(4)) for i in range(3) for j in range(2)
    ]
    return render(drops, shape, np.random.default_rng(seed), noise=1.0)


@pytest.fixture(scope="module")
def detector():
    return Detector(backend="torch")


def test_boxes_map_back_from_a_resampled_frame():
    img, truth = _scene()
    for s in (0.5, 2.0, 3.0):
        small = resample(img, s)
        sy, sx = small.shape[0] / img.shape[0], small.shape[1] / img.shape[1]
        # the boxes of the resampled frame, as the phase field would label them there
        fwd = truth.copy()
        fwd[:, 0], fwd[:, 1] = (truth[:, 0] + 0.5) * sx - 0.5, (truth[:, 1] + 0.5) * sy - 0.5
        fwd[:, 2:] *= [sx, sy]
        np.testing.assert_allclose(boxes_to_input(fwd, sx, sy), truth, atol=1e-9)
    assert detector_scale(28.0) == detector_scale(50.0) == 1.0 and detector_scale(21.0) == pytest.approx(35 / 21)
    assert detector_scale(100.0) == pytest.approx(0.35) and detector_scale(12.0) == pytest.approx(35 / 12)


def test_the_scaled_detector_finds_the_same_boxes_in_input_pixels(detector):
    img, truth = _scene()
    big = resample(img, 3.0)  # droplets 108 px: outside what the detector was trained on
    plain = detector([big])[0]
    scaled = ScaledDetector(detector, 1 / 3)([big])[0]
    assert len(scaled) == len(truth)
    centres = scaled[:, :2] + scaled[:, 2:4] / 2
    want = (truth[:, :2] + truth[:, 2:] / 2 + 0.5) * 3 - 0.5
    err = np.min(np.linalg.norm(centres[:, None] - want[None], axis=2), axis=1)
    assert err.max() < 3.0  # px of the 3x frame: within a pixel of the detector's scale
    np.testing.assert_allclose(np.sort(scaled[:, 2]), np.sort(truth[:, 2] * 3), rtol=0.1)
    want_boxes = np.column_stack([want - truth[:, 2:] * 3 / 2, truth[:, 2:] * 3])
    # at the input's own scale the detector boxes droplets badly (parts, or several boxes each: best
    # IoU 0.44-0.61 with the shipped detector); at its own scale, each droplet well
    assert (iou_matrix(want_boxes, plain[:, :4]).max(1) < 0.7).all()
    assert (iou_matrix(want_boxes, scaled[:, :4]).max(1) > 0.9).all()


@pytest.mark.parametrize("s", [0.4, 1.0, 3.0])
def test_the_droplet_size_is_estimated_at_any_magnification(detector, s):
    frames = [resample(_scene(seed)[0], s) for seed in range(2)]
    est = estimate_droplet_size(detector, frames)
    assert est.size_px == pytest.approx(37 * s, rel=0.15)  # boxes reach into the diffuse interface
    assert est.confident >= 10 and est.median_confidence > 0.9
    assert 20 <= est.size_px * detector_scale(est.size_px) <= 50


def test_nothing_to_see_gives_no_size_and_noise_is_not_droplets(detector):
    blank = [np.full((192, 320), 30, np.uint8)] * 2
    est = estimate_droplet_size(detector, blank)
    assert np.isnan(est.size_px) and est.confident == 0
    rng = np.random.default_rng(0)
    noise = [np.clip(rng.normal(128, 10, (192, 320)), 0, 255).astype(np.uint8) for _ in range(2)]
    for s in (0.5, 1.0, 2.0):
        assert not detectable(ScaledDetector(detector, s)(noise))
    assert detectable(detector([_scene()[0]]))


def test_low_contrast_frames_get_the_stretched_looks_and_native_ones_do_not(detector):
    from pipelines.scaling import candidate_looks
    from vision.detect.look import LEVELS, LevelledDetector, video_levels

    img = _scene()[0]
    names = [n for n, _ in candidate_looks(detector, [img])]
    assert names == ["native", "native, inverted"]
    faint = np.round(60 + 0.3 * (img.astype(float) - 20)).astype(np.uint8)  # 63 grey levels of contrast
    looks = dict(candidate_looks(detector, [faint]))
    assert list(looks) == [
        "native",
        "native, inverted",
        "native, levels stretched",
        "native, inverted, levels stretched",
    ]
    restored = looks["native, levels stretched"].look(faint)
    lo, hi = np.percentile(restored, [1, 99.5])
    assert abs(lo - LEVELS[0]) <= 3 and abs(hi - LEVELS[1]) <= 3
    np.testing.assert_array_equal(LevelledDetector(detector, invert=True).look(img), 255 - img)
    assert video_levels([np.zeros_like(img), img])[1] == video_levels([img])[1]  # an empty frame stretches nothing

"""Frames of one video brought to one exposure (vision.detect.exposure), as pipelines.track detects them."""

import numpy as np

from vision.detect.exposure import EXPOSURE_TOLERANCE, ExposureMatched, exposure_gain, reference_deciles


def _frame(rng, discs=((30, 40), (70, 90)), background=180.0, gain=1.0):
    """A brightfield-like frame: a mottled bright background with dark discs, every grey level times ``gain``."""
    yy, xx = np.mgrid[:120, :160]
    img = background + rng.normal(0, 4, (120, 160))
    for cy, cx in discs:
        img[(yy - cy) ** 2 + (xx - cx) ** 2 < 14**2] = 60.0
    return np.clip(np.round(img * gain), 0, 255).astype(np.uint8)


class _Seen:
    """A detector that records the frames it sees."""

    batch = 8

    def __init__(self):
        self.frames = []

    def __call__(self, frames):
        self.frames += list(frames)
        return [np.zeros((0, 5)) for _ in frames]


def test_a_gain_is_read_from_every_decile_and_objects_coming_and_going_are_none():
    rng = np.random.default_rng(3)
    reference = reference_deciles([_frame(rng) for _ in range(4)])
    for gain in (0.6, 0.8, 1.3):
        assert abs(exposure_gain(_frame(rng, gain=gain), reference) - gain) < 0.02
    crowded = _frame(rng, discs=((30, 40), (70, 90), (30, 120), (90, 30), (60, 60)))  # three more objects
    assert abs(exposure_gain(crowded, reference) - 1.0) < EXPOSURE_TOLERANCE
    assert exposure_gain(np.zeros((50, 50), np.uint8), reference) == 1.0  # a black frame tells nothing


def test_the_darker_frames_are_detected_at_the_reference_exposure_and_steady_ones_as_they_are():
    rng = np.random.default_rng(4)
    steady = [_frame(rng) for _ in range(4)]
    seen = _Seen()
    run = ExposureMatched(seen, reference_deciles(steady))
    dark = _frame(rng, gain=0.6)
    run([steady[0], dark])
    assert seen.frames[0] is steady[0]  # within the tolerance: its own pixels
    restored = seen.frames[1].astype(float)
    assert abs(np.median(restored) - np.median(steady[0])) < 3.0


def test_camera_videos_are_matched_and_the_solvers_frames_are_not():
    from pipelines.scaling import video_detector
    from pipelines.sources import ArraySource
    from vision.detect.exposure import ExposureMatched

    rng = np.random.default_rng(5)
    camera = ArraySource(np.stack([_frame(rng) for _ in range(4)]), name="video")
    settings = {"scale": 1.0, "detector": "segmentation, dark blobs"}
    assert isinstance(video_detector(_Seen(), settings, camera), ExposureMatched)

    class FramesFile(ArraySource):
        kind = "frames file"

    solver = FramesFile(np.stack([_frame(rng) for _ in range(4)]), name="frames.h5")
    assert not isinstance(video_detector(_Seen(), settings, solver), ExposureMatched)

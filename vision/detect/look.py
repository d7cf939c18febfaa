"""Frames brought to the solver's look before detection: polarity and grey levels.

The native detector was trained on frames that are linear in the
dispersed-phase fraction, droplets bright (~230) on a dark continuous phase
(~20). Many microscope videos differ from that only by an affine map of the
grey levels: dark droplets on a bright background (brightfield), or the same
droplets at a fraction of the contrast. :class:`LevelledDetector` undoes
such a map before the detector sees a frame: ``invert`` reads 255 - I;
``levels`` (lo, hi), one pair for the whole video (:func:`video_levels`,
so a frame without droplets is not stretched into noise), maps lo and hi to
20 and 230 after a Gaussian blur of ``smooth`` px (stretching the contrast
stretches the noise too). Boxes are unchanged (same pixels). Which look fits
a video is decided by the evidence of its first frames (pipelines.scaling).
"""

from __future__ import annotations

import numpy as np

from ..conventions import as_grey

LEVELS = (20.0, 230.0)  # the solver's continuous and dispersed grey levels (lbm.render)


def video_levels(frames) -> tuple[float, float]:
    """(lo, hi): the continuous phase and the droplet cores of a few frames.

    lo is the median of the frames' 1st grey-level percentiles, hi the largest
    99.5th percentile (some frames may hold no droplet), as
    vision.track.centroid.phase_levels reads one frame.
    """
    from ..track.centroid import phase_levels

    lv = np.array([phase_levels(as_grey(f)) for f in frames])
    return float(np.median(lv[:, 0])), float(max(lv[:, 1].max(), np.median(lv[:, 0]) + 1.0))


class LevelledDetector:
    """A detector that sees each frame inverted (``invert``) and/or with its ``levels`` mapped to LEVELS."""

    def __init__(self, detector, invert: bool = False, levels=None, smooth: float = 0.0):
        self.detector, self.invert, self.levels, self.smooth = detector, bool(invert), levels, float(smooth)
        self.batch = detector.batch

    def look(self, frame: np.ndarray) -> np.ndarray:
        f = as_grey(frame)
        if self.invert:
            f = 255 - f
        if self.levels is None:
            return f
        if self.smooth:
            import cv2

            f = cv2.GaussianBlur(f, (0, 0), self.smooth)
        lo, hi = self.levels
        out = (f.astype(np.float32) - lo) * np.float32((LEVELS[1] - LEVELS[0]) / (hi - lo)) + np.float32(LEVELS[0])
        return np.clip(np.round(out), 0, 255).astype(np.uint8)

    def __call__(self, frames) -> list[np.ndarray]:
        return self.detector([self.look(f) for f in frames])

"""The frames of one video brought to one exposure before detection.

A camera's auto-exposure, a flickering lamp or a stack of frames taken at
several exposures scales every grey level of a frame by one gain, the
background and the objects alike; a detector that reads grey levels fixed
for the video (the network's looks, vision.detect.look) then loses the
objects of the darker frames and invents some in the brighter. Each frame's
gain against the video's reference is the median, over the deciles 10-90,
of the ratio of the frame's decile to the reference's: one gain moves every
decile alike, while objects coming and going move only the deciles at
their grey level. A frame whose gain departs from 1 by more than
EXPOSURE_TOLERANCE is scaled back by it; the others are left as they are,
so a steady video is detected on its own pixels.
"""

from __future__ import annotations

import numpy as np

from ..conventions import as_grey

#: a frame whose gain departs from the reference's by less than this share is detected as it is
EXPOSURE_TOLERANCE = 0.05
#: the grey-level percentiles compared
DECILES = np.arange(10, 100, 10)


def deciles(frame) -> np.ndarray:
    """The grey level at each of DECILES of a frame (grey, float), on every second row and column."""
    return np.percentile(as_grey(frame)[::2, ::2], DECILES).astype(float)


def reference_deciles(frames) -> np.ndarray:
    """The video's reference: the median over ``frames`` (a few of its first) of their :func:`deciles`."""
    return np.median([deciles(f) for f in frames], axis=0)


def exposure_gain(frame, reference: np.ndarray) -> float:
    """How much brighter ``frame`` is exposed than the reference (module docstring); 1 where the deciles are too
    dark to tell (a black frame)."""
    own = deciles(frame)
    usable = (reference >= 2.0) & (own >= 2.0)  # a grey level or two says nothing of a gain
    if not usable.any():
        return 1.0
    return float(np.median(own[usable] / reference[usable]))


class ExposureMatched:
    """A detector (frames -> per-frame detections) that sees each frame at the reference's exposure."""

    def __init__(self, detector, reference: np.ndarray):
        self.detector, self.reference, self.batch = detector, np.asarray(reference, float), detector.batch

    def matched(self, frame) -> np.ndarray:
        """``frame`` scaled back by its :func:`exposure_gain` where that departs from 1 by EXPOSURE_TOLERANCE."""
        grey = as_grey(frame)
        gain = exposure_gain(grey, self.reference)
        if abs(gain - 1.0) <= EXPOSURE_TOLERANCE:
            return frame
        return np.clip(np.round(grey.astype(np.float32) / np.float32(gain)), 0, 255).astype(np.uint8)

    def __call__(self, frames) -> list[np.ndarray]:
        return self.detector([self.matched(f) for f in frames])

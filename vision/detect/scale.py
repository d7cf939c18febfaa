"""Droplet scale: find the typical droplet size of frames and detect at the detector's own scale.

The detector was trained on droplets 20-50 px across and finds them best
from ~30 px up (``KEPT_SIZE_PX``); microscope videos come at any
magnification. :func:`estimate_droplet_size`
runs the detector on a few frames rescaled by each of ``CANDIDATE_SCALES``
and keeps the scale whose detections are most confident and within the
trained size range; the typical droplet size is the median box size there,
in input pixels. :func:`detector_scale` turns a size into the factor that
brings it to ``TARGET_SIZE_PX`` (1 inside ``KEPT_SIZE_PX``: frames that
already look like the training tiles are never resampled), and
:class:`ScaledDetector` detects on rescaled frames and maps the boxes back.

Sizes are sqrt(w h) of the boxes (px). Coordinates follow
``vision.conventions``: pixel centres at integers, so an edge at e' in a
frame resampled by s (corners aligned, as OpenCV resizes) is at
(e' + 1/2) / s - 1/2 in the input.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from ..conventions import as_grey

# droplets of these sizes (px) are detected as they come; others are resampled to TARGET_SIZE_PX.
# The training tiles hold 20-50 px droplets, but small ones track better upsampled: the simple
# channel at 0.5x (21 px) scores MOTA 0.913 as it is, 0.934 at 35 px; the tapered one at 0.7x
# (24 px, motion only) 0.941 and 0.949 (IDF1 0.890 and 0.947); at 2x (87 px) downsampled 0.939
KEPT_SIZE_PX = (28.0, 50.0)
TARGET_SIZE_PX = 35.0
# up to 2.8x: droplets under MIN_INPUT_SIZE_PX are too few pixels to track, and upsampled sensor noise
# grows blobs the detector takes for droplets
CANDIDATE_SCALES = (0.125, 0.18, 0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8)
MIN_INPUT_SIZE_PX = 8.0
# detections trusted when estimating: within this size range (px, at the detector's scale), this confident
TRUSTED_SIZE_PX = (14.0, 70.0)
CONFIDENT = 0.5
# droplets are found with confidence ~1 (median 0.9998 in the simple channel); noise the detector
# hallucinates droplets in (Gaussian, sigma 10-40 grey levels) comes at a median of 0.52-0.63
DETECTABLE_MEDIAN = 0.8
MAX_PIXELS = 1_000_000  # the largest resampled frame the estimate runs on (a centre crop beyond)


def resample(frame: np.ndarray, scale: float) -> np.ndarray:
    """The frame resampled by ``scale`` (area averaging down, bilinear up); corners aligned."""
    if scale == 1.0:
        return frame
    h, w = frame.shape
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return cv2.resize(frame, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)


def boxes_to_input(d: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """Boxes (x, y, w, h, ...) found in a frame resampled by (sx, sy), in the input frame's pixels."""
    d = d.copy()
    d[:, 0] = (d[:, 0] + 0.5) / sx - 0.5
    d[:, 1] = (d[:, 1] + 0.5) / sy - 0.5
    d[:, 2] /= sx
    d[:, 3] /= sy
    return d


class ScaledDetector:
    """A detector run on frames resampled by ``scale``; boxes in the input frames' pixels."""

    def __init__(self, detector, scale: float):
        self.detector, self.scale = detector, float(scale)
        self.batch = max(1, int(detector.batch / max(1.0, self.scale**2)))  # memory grows with s^2

    def __call__(self, frames) -> list[np.ndarray]:
        if self.scale == 1.0:
            return self.detector(frames)
        grey = [as_grey(f) for f in frames]
        h, w = grey[0].shape
        small = [resample(g, self.scale) for g in grey]
        sy, sx = small[0].shape[0] / h, small[0].shape[1] / w  # the exact factors after rounding
        out = []
        for k in range(0, len(small), self.batch):
            out += [boxes_to_input(d, sx, sy) for d in self.detector(small[k : k + self.batch])]
        return out


@dataclasses.dataclass
class SizeEstimate:
    size_px: float  # typical droplet size sqrt(w h) in input pixels; nan when nothing was found
    scale: float  # the resampling at which the detections were found
    confident: int  # detections of confidence >= CONFIDENT and trusted size at that scale
    frames: int  # frames looked at
    median_confidence: float


def _centre_crop(frame, scale):
    h, w = frame.shape
    k = min(1.0, np.sqrt(MAX_PIXELS / (h * w * scale * scale)))
    ch, cw = max(32, int(h * k)), max(32, int(w * k))
    y0, x0 = (h - min(h, ch)) // 2, (w - min(w, cw)) // 2
    return frame[y0 : y0 + ch, x0 : x0 + cw]


def median_size(boxes) -> float:
    """The median droplet size sqrt(w h) of boxes (x, y, w, h, ...), px; NaN when there are none."""
    b = np.asarray(boxes, float)
    return float(np.median(np.sqrt(b[:, 2] * b[:, 3]))) if len(b) else float("nan")


def estimate_droplet_size(detector, frames, scales=CANDIDATE_SCALES) -> SizeEstimate:
    """The typical droplet size of ``frames`` (a few grey frames) as the detector sees it.

    Each scale's score is the summed confidence of its trusted detections
    (confidence >= CONFIDENT, size within TRUSTED_SIZE_PX at that scale);
    the best scale wins, ties (within 10 %) going to the scale at which the droplets'
    median box is nearest TARGET_SIZE_PX.
    """
    frames = [as_grey(f) for f in frames]
    results = []
    for s in scales:
        crops = [_centre_crop(f, s) for f in frames]
        dets = np.concatenate(ScaledDetector(detector, s)(crops) + [np.zeros((0, 5))])
        size = np.sqrt(np.abs(dets[:, 2] * dets[:, 3]))  # in input px
        ok = (dets[:, 4] >= CONFIDENT) & (size >= MIN_INPUT_SIZE_PX)
        ok &= (size * s >= TRUSTED_SIZE_PX[0]) & (size * s <= TRUSTED_SIZE_PX[1])
        results.append((dets[ok, 4].sum(), s, dets[ok]))
    best = max(score for score, _, _ in results)
    if best == 0:
        return SizeEstimate(float("nan"), 1.0, 0, len(frames), float("nan"))

    # among the scales that find as much (within 10 %), the one at which the detector sees the
    # droplets nearest its own size: a detector may box larger ones confidently but too small
    # (one fine-tuned on the solver's scenes, a 3x frame of 37 px droplets, 111 px: median box
    # 89 px at scale 0.7, 108 px at 0.35)
    def home(r):
        return abs(np.log(median_size(r[2]) * r[1] / TARGET_SIZE_PX))

    _, s, dets = min((r for r in results if r[0] >= 0.9 * best), key=home)
    size = median_size(dets)
    return SizeEstimate(size, s, len(dets), len(frames), float(np.median(dets[:, 4])))


def _confident(detections) -> np.ndarray:
    """The confidences >= CONFIDENT of per-frame (N, 5) detections, all frames together."""
    conf = np.concatenate([np.asarray(d).reshape(-1, 5)[:, 4] for d in detections] + [np.zeros(0)])
    return conf[conf >= CONFIDENT]


def certainty(detections) -> float:
    """Sum of confidence^4 over detections of confidence >= CONFIDENT: what tells two looks of a video apart.

    Two looks often find the same droplets (the same count, summed confidences
    within 2 %); the fourth power weighs how sure each find is: on the tapered
    channel at a third of its contrast plus noise, the frames as they are
    (median confidence 0.984) track at MOTA 0.897, their stretched levels
    (0.994) at 0.944.
    """
    return float((_confident(detections) ** 4).sum())


def detectable(detections, median=None) -> bool:
    """Whether per-frame detections hold droplets: some of confidence >= CONFIDENT, at a median >= ``median``
    (default DETECTABLE_MEDIAN)."""
    conf = _confident(detections)
    return bool(len(conf) and np.median(conf) >= (DETECTABLE_MEDIAN if median is None else median))


def detector_scale(size_px: float) -> float:
    """The resampling that brings droplets of ``size_px`` to the detector's scale (1 inside KEPT_SIZE_PX)."""
    lo, hi = KEPT_SIZE_PX
    if lo <= size_px <= hi:
        return 1.0
    return TARGET_SIZE_PX / size_px

"""The droplets' scale and look in frames nobody labelled: what ``pipelines.track`` detects at.

:func:`droplet_scale` takes the typical droplet size (given, or estimated by
the detector from the first frames: vision.detect.scale), which of the shipped
detectors (the one trained on the solver's look, or the one trained on camera
looks) finds the droplets best, the resampling
that brings it to the detector's trained 20-50 px, and whether the droplets
are darker than their surroundings (the centroids then read the inverted
grey levels). No confident droplet in the first frames raises
:class:`NothingDetectable`: a run that would only produce an empty or
spurious result stops and says so.
"""

from __future__ import annotations

import numpy as np

from vision.detect.scale import (
    CANDIDATE_SCALES,
    CONFIDENT,
    DETECTABLE_MEDIAN,
    ScaledDetector,
    detectable,
    detector_scale,
    estimate_droplet_size,
)

from .sources import probe_frames


class NothingDetectable(ValueError):
    """The first frames hold no droplet the detector can find."""


def droplet_scale(detectors, source, droplet_size=None) -> tuple[object, dict]:
    """(detector, settings): the detector to use, the droplet size (given or estimated) and the scale.

    ``detectors``: a Detector, or (name, Detector) pairs in order of preference
    (the first is the native one). Each looks at the first frames; the one
    with the most evidence (summed confidence of trusted detections) wins,
    ties within 10 % going to the earlier. Raises NothingDetectable when no
    confident droplets are found in the first frames at the chosen scale.
    """
    pairs = list(detectors) if isinstance(detectors, (list, tuple)) else [("given", detectors)]
    probe = probe_frames(source)
    looks = []
    for name, det in pairs:
        if droplet_size is None:
            est = estimate_droplet_size(det, probe)
            looks.append((est.score, name, det, est.size_px))
        else:
            dets = ScaledDetector(det, detector_scale(droplet_size))(probe)
            conf = np.concatenate([d[:, 4] for d in dets])
            looks.append((float(conf[conf >= CONFIDENT].sum()), name, det, float(droplet_size)))
    best = max(look[0] for look in looks)
    _, name, det, size = next(look for look in looks if look[0] >= 0.9 * best)
    if droplet_size is None:
        origin, where = (
            f"estimated from {len(probe)} frames",
            (f"at any scale from {CANDIDATE_SCALES[0]}x to {CANDIDATE_SCALES[-1]}x"),
        )
    else:
        origin, where = "given", f"with {size:g} px droplets"
    if np.isfinite(size):
        scale = detector_scale(size)
        dets = ScaledDetector(det, scale)(probe)
    if not np.isfinite(size) or not detectable(dets):
        raise NothingDetectable(
            f"{source.path}: no droplets the detector can find in the first {len(probe)} frames {where} "
            f"(confidence >= {CONFIDENT}, median >= {DETECTABLE_MEDIAN}); too little contrast, no droplets yet, "
            "or not droplets" + ("; --droplet-size PX sets the scale" if droplet_size is None else "")
        )
    return det, {
        "detector": name,
        "droplet_size_px": round(size, 2),
        "droplet_size_from": origin,
        "scale": scale,
        "dark_droplets": dark_droplets(probe, dets),
    }


def dark_droplets(frames, detections) -> bool:
    """Whether the droplets are darker than their surroundings (brightfield), from confident boxes' centres."""
    inside, frame_median = [], []
    for f, d in zip(frames, detections):
        d = d[d[:, 4] >= CONFIDENT]
        h, w = f.shape
        cx = np.clip(np.round(d[:, 0] + d[:, 2] / 2).astype(int), 0, w - 1)
        cy = np.clip(np.round(d[:, 1] + d[:, 3] / 2).astype(int), 0, h - 1)
        inside.append(f[cy, cx].astype(float))
        frame_median.append(np.median(f))
    inside = np.concatenate(inside)
    return bool(len(inside) and np.median(inside) < np.median(frame_median))

"""The droplets' scale and look in frames nobody labelled: what ``pipelines.track`` detects at.

:func:`droplet_scale` takes the typical droplet size (given, or estimated by
the detector from the first frames: vision.detect.scale), the resampling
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


def droplet_scale(detector, source, droplet_size=None) -> dict:
    """The droplet size (given or estimated from the first frames) and the scale to detect at.

    Raises NothingDetectable when no confident droplet is found in the first frames at that scale.
    """
    probe = probe_frames(source)
    if droplet_size is None:
        size, origin = estimate_droplet_size(detector, probe).size_px, f"estimated from {len(probe)} frames"
        where = f"at any scale from {CANDIDATE_SCALES[0]}x to {CANDIDATE_SCALES[-1]}x"
    else:
        size, origin = float(droplet_size), "given"
        where = f"with {size:g} px droplets"
    if np.isfinite(size):
        scale = detector_scale(size)
        dets = ScaledDetector(detector, scale)(probe)
    if not np.isfinite(size) or not detectable(dets):
        raise NothingDetectable(
            f"{source.path}: no droplets the detector can find in the first {len(probe)} frames {where} "
            f"(confidence >= {CONFIDENT}, median >= {DETECTABLE_MEDIAN}); too little contrast, no droplets yet, "
            "or not droplets" + ("; --droplet-size PX sets the scale" if droplet_size is None else "")
        )
    return {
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

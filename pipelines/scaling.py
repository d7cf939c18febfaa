"""The droplets' scale and look in frames nobody labelled: what ``pipelines.track`` detects at.

:func:`droplet_scale` finds the typical droplet size (given, or estimated by
the detector from the first frames: vision.detect.scale), the look that
finds the droplets most surely (the frames as they are, inverted, or with
stretched grey levels: vision.detect.look; or the detector trained on camera
looks), the resampling that brings the droplets into the 28-50 px the
detector finds best, and whether they are darker than their surroundings
(the centroids then read the inverted grey levels). No confident droplet in
the first frames raises :class:`NothingDetectable`: a run that would only
produce an empty or spurious result stops and says so.
"""

from __future__ import annotations

import numpy as np

from vision.detect.look import LevelledDetector, video_levels
from vision.detect.scale import (
    CANDIDATE_SCALES,
    CONFIDENT,
    DETECTABLE_MEDIAN,
    ScaledDetector,
    certainty,
    detectable,
    detector_scale,
    estimate_droplet_size,
)

from .sources import probe_frames


class NothingDetectable(ValueError):
    """The first frames hold no droplet the detector can find."""


#: grey levels between the continuous phase and the droplet cores under which the stretched looks are tried
LOW_CONTRAST = 150.0
#: a look within this share of the best one's certainty counts as a tie, won by the earlier (simpler) look
LOOK_TIE = 0.03


def candidate_looks(detector, probe, name="native", camera=None) -> list:
    """(name, detector) pairs to try, in order of preference.

    The detector as it is; on inverted frames (dark droplets on a bright
    background); where the first frames' contrast is under LOW_CONTRAST, on
    frames whose grey levels are stretched to the solver's (both polarities);
    and the detector trained on camera looks, if given.
    """
    out = [(name, detector), (f"{name}, inverted", LevelledDetector(detector, invert=True))]
    lo, hi = video_levels(probe)
    if hi - lo < LOW_CONTRAST:
        inv = video_levels([255 - f for f in probe])
        out.append((f"{name}, levels stretched", LevelledDetector(detector, levels=(lo, hi), smooth=1.0)))
        out.append((f"{name}, inverted, levels stretched", LevelledDetector(detector, True, inv, smooth=1.0)))
    if camera is not None:
        out.append(("camera", camera))
    return out


def droplet_scale(detector, source, droplet_size=None, camera=None, name="native") -> tuple[object, dict]:
    """(detector, settings): the look to detect in, the droplet size (given or estimated) and the scale.

    Each of :func:`candidate_looks` finds the droplet size in the first frames
    and detects them at the scale it would run at; the look whose detections
    are most certain (vision.detect.scale.certainty) wins, ties within
    LOOK_TIE going to the earlier. Raises NothingDetectable when the winner
    finds no confident droplets.
    """
    probe = probe_frames(source)
    looks = []
    for look_name, det in candidate_looks(detector, probe, name, camera):
        size = estimate_droplet_size(det, probe).size_px if droplet_size is None else float(droplet_size)
        dets = ScaledDetector(det, detector_scale(size))(probe) if np.isfinite(size) else []
        looks.append((certainty(dets), look_name, det, size, dets))
    best = max(look[0] for look in looks)
    _, chosen, det, size, dets = next(look for look in looks if look[0] >= (1 - LOOK_TIE) * best)
    if droplet_size is None:
        origin = f"estimated from {len(probe)} frames"
        where = f"at any scale from {CANDIDATE_SCALES[0]}x to {CANDIDATE_SCALES[-1]}x"
    else:
        origin, where = "given", f"with {size:g} px droplets"
    if not np.isfinite(size) or not detectable(dets):
        raise NothingDetectable(
            f"{source.path}: no droplets the detector can find in the first {len(probe)} frames {where} "
            f"(confidence >= {CONFIDENT}, median >= {DETECTABLE_MEDIAN}); too little contrast, no droplets yet, "
            "or not droplets" + ("; --droplet-size PX sets the scale" if droplet_size is None else "")
        )
    return det, {
        "detector": chosen,
        "droplet_size_px": round(size, 2),
        "droplet_size_from": origin,
        "scale": detector_scale(size),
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

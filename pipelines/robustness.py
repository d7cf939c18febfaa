"""Robustness: the channels' frames as other cameras would show them, tracked as ``pipelines.track`` tracks.

Each variant of a channel's frames (and its ground-truth boxes) goes through
the stages of ``pipelines.track`` (droplet size estimated from the first
frames, detection at the detector's scale, DeepSORT, centroids) and is scored
against the solver's ground truth like the native frames:

* ``inverted``: 255 - I (dark droplets on a bright background, as brightfield shows them);
* ``low contrast + noise``: I' = m + 0.35 (I - m) + N(0, 6^2), m the frame's mean
  (210 grey levels between the phases become 74);
* rescaled (simple 0.5x and 2x, tapered 0.7x and 1.5x): OpenCV's area/bilinear
  resampling, boxes mapped with the pixel-centre convention of vision.conventions.
"""

from __future__ import annotations

import time

import numpy as np

from vision.detect.scale import ScaledDetector, resample

from .detection_stage import detect_all
from .mot_metrics import tracking_metrics
from .scaling import NothingDetectable, droplet_scale
from .sources import ArraySource
from .tracking_stage import rows_array, track_all

VARIANTS = {
    "simple": ("native", "inverted", "low contrast + noise", "0.5x", "2x"),
    "tapered": ("native", "inverted", "low contrast + noise", "0.7x", "1.5x"),
}
CONTRAST_FACTOR, NOISE_SIGMA = 0.35, 6.0
MOTA_TOLERANCE = 0.03  # a variant's MOTA within this of the native frames' (issue 13)


def variant(frames: np.ndarray, gt: np.ndarray, name: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(frames, ground-truth rows (frame, id, x, y, w, h)) of a named variant of uint8 (T, ny, nx) frames."""
    gt = np.asarray(gt, float).copy()
    if name == "native":
        return frames, gt
    if name == "inverted":
        return 255 - frames, gt
    if name == "low contrast + noise":
        rng = np.random.default_rng(seed)
        m = frames.mean(axis=(1, 2), keepdims=True)
        out = m + CONTRAST_FACTOR * (frames - m) + rng.normal(0, NOISE_SIGMA, frames.shape)
        return np.clip(np.round(out), 0, 255).astype(np.uint8), gt
    if name.endswith("x"):
        s = float(name[:-1])
        out = np.stack([resample(f, s) for f in frames])
        sy, sx = out.shape[1] / frames.shape[1], out.shape[2] / frames.shape[2]
        gt[:, 2] = (gt[:, 2] + 0.5) * sx - 0.5
        gt[:, 3] = (gt[:, 3] + 0.5) * sy - 0.5
        gt[:, 4] *= sx
        gt[:, 5] *= sy
        return out, gt
    raise ValueError(f"unknown variant {name!r}")


def track_and_score(
    frames, gt, detector, camera=None, embedder=None, progress=False, name="frames", association="droplet"
) -> dict:
    """pipelines.track's stages on in-memory frames, scored against ``gt`` rows (MOTA, IDF1, HOTA, ...).

    ``detector``, ``camera``: the native and the camera-look detectors (pipelines.scaling.droplet_scale);
    ``association``: "droplet" or "deepsort" (pipelines.tracking_stage.track_all).
    """
    source = ArraySource(frames, name)
    t0 = time.perf_counter()
    try:
        detector, scale = droplet_scale(detector, source, camera=camera)
    except NothingDetectable as exc:
        return {"nothing_detectable": str(exc), "MOTA": None, "IDF1": None, "HOTA": None}
    dets, _ = detect_all(ScaledDetector(detector, scale["scale"]), source, progress, desc=f"detect ({name})")
    rows, _, _ = track_all(
        source, dets, embedder, progress, f"track ({name})", dark=scale["dark_droplets"], association=association
    )
    m = tracking_metrics(gt, rows_array(rows)[:, :6], len(frames))
    return {
        **scale,
        **{k: m[k] for k in ("MOTA", "IDF1", "HOTA", "IDSW", "CLR_FN", "CLR_FP")},
        "fps": round(len(frames) / (time.perf_counter() - t0), 2),
    }


def robustness_table(
    frames, gt, channel, detector, camera=None, embedder=None, progress=False, association="droplet"
) -> list[dict]:
    """One row per variant of ``VARIANTS[channel]``: its scores and the drop in MOTA from the native frames."""
    rows = []
    for name in VARIANTS[channel]:
        f, g = variant(frames, gt, name)
        r = {"channel": channel, "variant": name, "frame_size": [int(f.shape[2]), int(f.shape[1])]}
        rows.append(r | track_and_score(f, g, detector, camera, embedder, progress, f"{channel} {name}", association))
    native = rows[0]["MOTA"]
    for r in rows:
        r["mota_drop"] = None if r["MOTA"] is None or native is None else round(native - r["MOTA"], 4)
        r["within_tolerance"] = r["mota_drop"] is not None and r["mota_drop"] <= MOTA_TOLERANCE
    return rows

"""Tracking stage: DeepSORT over per-frame detections, with or without the appearance embedder, timed."""
from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from vision.tracker import Tracker


def track_all(source, detections, embedder=None, progress=True, desc="track", box="detection", **tracker_kw):
    """Run DeepSORT; return (rows, seconds embedding, seconds tracking).

    rows: (frame, track_id, x, y, w, h, confidence) for confirmed tracks updated in that frame
    (0-based frames). ``box="detection"`` writes the box of the detection the track was
    associated with (default: a droplet that grows at the nozzle or accelerates after
    pinch-off is measured where it is, not where the constant-velocity Kalman state lags);
    ``box="kalman"`` writes the filtered state, as the DeepSORT reference does.
    ``source`` is only read when an embedder needs the image crops.
    """
    if box not in ("detection", "kalman"):
        raise ValueError(f"box must be 'detection' or 'kalman', not {box!r}")
    tracker = Tracker(**tracker_kw)
    rows, t_embed, t_track = [], 0.0, 0.0
    frames = iter(source) if embedder is not None else iter(lambda: None, 0)
    for k, det in enumerate(tqdm(detections, desc=desc, unit="frame", disable=not progress, mininterval=1.0)):
        image = next(frames)
        feats = None
        if embedder is not None:
            t0 = time.perf_counter()
            feats = embedder(image, det[:, :4])
            t_embed += time.perf_counter() - t0
        t0 = time.perf_counter()
        live = tracker.step(det[:, :4], det[:, 4], feats)
        t_track += time.perf_counter() - t0
        for t in live:
            d = det[t.detection]
            rows.append((k, t.track_id, *(d[:4] if box == "detection" else t.box), d[4]))
    return rows, t_embed, t_track


def rows_array(rows) -> np.ndarray:
    """(N, 7) float array of track rows (empty-safe)."""
    return np.asarray(rows, float).reshape(-1, 7)

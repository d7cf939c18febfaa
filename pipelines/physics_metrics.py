"""Physics checks of the tracks against the solver's exact droplets.

Per frame the tracks are matched one-to-one to the ground-truth droplets
(Hungarian on IoU, IoU >= 0.5, as CLEAR MOT does). For every match:

* centroid error: distance (px) between the track's measured centroid
  (columns cx, cy of the rows; the box centre for 7-column rows) and the
  droplet's exact mass-weighted centroid;
* velocity error: along a droplet's life, for consecutive frames matched to
  the same track, the difference (px/frame) between the finite-difference
  velocity of the measured centroid and that of the exact centroid.

For each break-up event, each child droplet is looked at over the frames
after its birth: did it get a track that did not exist before the break-up
(a new track), keep the parent's track, or stay unmatched?
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from vision.conventions import iou_matrix

IOU_MATCH = 0.5


def with_centroids(tracks) -> np.ndarray:
    """Rows (N, 9): (frame, track_id, x, y, w, h, conf, cx, cy); 7-column rows get their box centres."""
    t = np.asarray(tracks, float)
    if t.ndim == 2 and t.shape[1] == 9:
        return t
    t = t.reshape(-1, 7)
    return np.column_stack([t, t[:, 2] + t[:, 4] / 2, t[:, 3] + t[:, 5] / 2])


def match_frames(truth: np.ndarray, tracks: np.ndarray, n_frames: int) -> np.ndarray:
    """Matches as (N, 6) rows: frame, droplet_id, track_id, centroid error dx, dy (px), iou."""
    out = []
    for f in range(n_frames):
        g = truth[truth["frame"] == f]
        t = tracks[tracks[:, 0] == f]
        if not len(g) or not len(t):
            continue
        gb = np.stack([g["x"], g["y"], g["w"], g["h"]], 1).astype(float)
        iou = iou_matrix(gb, t[:, 2:6])
        r, c = linear_sum_assignment(-iou)
        ok = iou[r, c] >= IOU_MATCH
        r, c = r[ok], c[ok]
        bx, by = t[c, 7], t[c, 8]
        out += list(zip([f] * len(r), g["droplet_id"][r], t[c, 1], bx - g["cx"][r], by - g["cy"][r], iou[r, c]))
    return np.asarray(out, float).reshape(-1, 6)


def centroid_errors(matches: np.ndarray) -> np.ndarray:
    return np.hypot(matches[:, 3], matches[:, 4])


def velocity_errors(matches: np.ndarray, truth: np.ndarray, tracks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(|v_track - v_true| px/frame, |v_true| px/frame) for consecutive matched frames of one droplet+track."""
    true_c = {
        (int(f), int(i)): (cx, cy)
        for f, i, cx, cy in zip(truth["frame"], truth["droplet_id"], truth["cx"], truth["cy"])
    }
    track_c = {(int(r[0]), int(r[1])): (r[7], r[8]) for r in tracks}
    pairs = {(int(f), int(d)): int(t) for f, d, t in matches[:, :3]}
    err, speed = [], []
    for (f, d), t in pairs.items():
        if pairs.get((f - 1, d)) != t:
            continue
        vt = np.subtract(track_c[(f, t)], track_c[(f - 1, t)])
        vg = np.subtract(true_c[(f, d)], true_c[(f - 1, d)])
        err.append(np.hypot(*(vt - vg)))
        speed.append(np.hypot(*vg))
    return np.array(err), np.array(speed)


def breakup_outcomes(events: np.ndarray, matches: np.ndarray, tracks: np.ndarray, window: int = 5) -> dict:
    """Counts of break-up children that got a new track / kept the parent's track / stayed unmatched."""
    first_seen = {}
    for f, i in tracks[:, :2]:
        first_seen.setdefault(int(i), int(f))
    match = {(int(f), int(d)): int(t) for f, d, t in matches[:, :3]}
    out = {"breakups": 0, "children": 0, "new_track": 0, "parent_track": 0, "unmatched": 0}
    for e in events[events["kind"] == b"breakup"]:
        f, parent = int(e["frame"]), int(e["droplet_id"])
        kids = [int(c) for c in e["other_ids"].decode().split(",") if c]
        parent_track = match.get((f - 1, parent))
        out["breakups"] += 1
        for kid in kids:
            out["children"] += 1
            got = next((match[(g, kid)] for g in range(f, f + window) if (g, kid) in match), None)
            if got is None:
                out["unmatched"] += 1
            elif got == parent_track or first_seen.get(got, f) < f:
                out["parent_track"] += 1
            else:
                out["new_track"] += 1
    return out


def physics_metrics(truth, events, tracks, n_frames: int, lineage=None) -> dict:
    """(metrics, per-match centroid errors in px): centroid RMSE / max / median (px), velocity RMSE
    (px/frame) and break-up outcomes; with ``lineage`` (the births, break-ups and merges found,
    pipelines.lineage_stage) also ``events``, those scored against the solver's (pipelines.event_metrics),
    on the same matches."""
    tracks = with_centroids(tracks)
    m = match_frames(truth, tracks, n_frames)
    e = centroid_errors(m)
    ve, speed = velocity_errors(m, truth, tracks)
    out = {
        "matched": int(len(m)),
        "centroid_rmse_px": float(np.sqrt(np.mean(e**2))) if len(e) else None,
        "centroid_max_px": float(e.max()) if len(e) else None,
        "centroid_median_px": float(np.median(e)) if len(e) else None,
        "velocity_rmse_px_per_frame": float(np.sqrt(np.mean(ve**2))) if len(ve) else None,
        "mean_speed_px_per_frame": float(speed.mean()) if len(speed) else None,
        "velocity_relative_rmse": float(np.sqrt(np.mean(ve**2)) / speed.mean())
        if len(ve) and speed.mean() > 0
        else None,
        "breakup": breakup_outcomes(events, m, tracks),
    }
    if lineage is not None:
        from .event_metrics import event_scores

        out["events"] = event_scores(list(lineage), events, truth, m)
    return out, e

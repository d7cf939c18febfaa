"""The dispersed phase's mean velocity field from the tracks, beside the solver's, and events along the channel.

A tracked droplet's velocity at frame t is the central difference of its
centroid, (c(t+1) - c(t-1)) / 2 px/frame, where its track holds both
neighbouring frames and none of the three boxes touches the frame's border
(a cut droplet's visible centroid is not its own). Each sample is spread
over the bins its box's inscribed ellipse covers, in proportion to the
pixels it covers there, as the solver's nodes are: the exact field
(lbm.dispersed_velocity) sums the velocity of every node of an uncut
droplet into the bin the node lies in. A bin's tracked mean is the
area-weighted mean of the samples covering it; its ``samples`` are the
droplet-frames that cover it.

The fields are compared by the relative RMS difference over the bins
holding at least MIN_SAMPLES samples where the solver's dispersed nodes
cover at least MIN_COVERAGE of the area the tracks' ellipses do (both in
px^2 summed over the frames; in a bin the droplets fill, the two are
alike): a bin the ellipses graze but the phase field reaches with a node
or two has no exact mean to compare with. sqrt(sum |v_tracks -
v_exact|^2 / sum |v_exact|^2).

Velocities are in px/frame; a solver's frames are one pixel a node and
``steps_per_frame`` steps apart, so lu/ts = px/frame / steps_per_frame.
"""

from __future__ import annotations

import numpy as np

from lbm.dispersed_velocity import grid_shape

from .size_distribution import uncut

#: a bin is compared where at least this many droplet-frames cover it
MIN_SAMPLES = 20
#: ... and the solver's dispersed nodes cover at least this share of the area the tracks' ellipses cover there
MIN_COVERAGE = 0.1
#: sub-pixel grid (per side) on which a box's ellipse is rasterised into bins
ELLIPSE_SAMPLES = 8


def track_velocities(rows: np.ndarray, frame_shape) -> np.ndarray:
    """(M, 6) samples ``frame, cx, cy, vx, vy, row``: a droplet's centroid (px), its velocity (px/frame) by
    central differences of uncut boxes (module docstring), and the index of its row in ``rows``.

    ``rows``: track rows (frame, id, x, y, w, h, conf, cx, cy).
    """
    rows = np.asarray(rows, float).reshape(len(rows), -1) if len(rows) else np.zeros((0, 9))
    if len(rows) < 3:
        return np.zeros((0, 6))
    order = np.lexsort((rows[:, 0], rows[:, 1]))
    r = rows[order]
    ok = uncut(r, frame_shape)
    same_prev = (r[1:-1, 1] == r[:-2, 1]) & (r[1:-1, 0] == r[:-2, 0] + 1)
    same_next = (r[1:-1, 1] == r[2:, 1]) & (r[1:-1, 0] == r[2:, 0] - 1)
    keep = same_prev & same_next & ok[:-2] & ok[1:-1] & ok[2:]
    mid = np.flatnonzero(keep) + 1
    v = (r[mid + 1, 7:9] - r[mid - 1, 7:9]) / 2.0
    return np.column_stack([r[mid, 0], r[mid, 7], r[mid, 8], v, order[mid]])


def _ellipse_points(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sample index, x, y) of the sub-pixel points inside each box's inscribed ellipse."""
    s = (np.arange(ELLIPSE_SAMPLES) + 0.5) / ELLIPSE_SAMPLES  # in (0, 1)
    u, w = np.meshgrid(s, s)
    inside = (u - 0.5) ** 2 + (w - 0.5) ** 2 <= 0.25
    u, w = u[inside], w[inside]
    x = boxes[:, 0:1] + u[None] * boxes[:, 2:3]
    y = boxes[:, 1:2] + w[None] * boxes[:, 3:4]
    k = np.repeat(np.arange(len(boxes)), len(u))
    return k, x.ravel(), y.ravel()


def tracked_field(rows: np.ndarray, frame_shape, bin_px: float) -> dict:
    """The tracks' mean velocity per bin: ``samples``, ``vx``, ``vy`` (px/frame; NaN where none), ``area`` (px^2 of
    the samples' ellipses in the bin, summed), (rows, cols).

    ``frame_shape`` (H, W) in px; bins of ``bin_px`` px from the frame's corner (pixel centres at integers).
    """
    n_rows, n_cols = grid_shape((int(frame_shape[0]), int(frame_shape[1])), int(bin_px))
    samples = track_velocities(rows, frame_shape)
    rows = np.asarray(rows, float).reshape(len(rows), -1) if len(rows) else np.zeros((0, 9))
    weight, sx, sy, seen = (np.zeros(n_rows * n_cols) for _ in range(4))
    if len(samples):
        boxes = rows[samples[:, 5].astype(int), 2:6]
        area = np.pi * boxes[:, 2] * boxes[:, 3] / 4.0
        k, x, y = _ellipse_points(boxes)
        share = area[k] / np.bincount(k, minlength=len(boxes))[k]  # px^2 each point stands for
        bx = np.clip(np.floor((x + 0.5) / bin_px).astype(int), 0, n_cols - 1)
        by = np.clip(np.floor((y + 0.5) / bin_px).astype(int), 0, n_rows - 1)
        b = by * n_cols + bx
        weight = np.bincount(b, weights=share, minlength=n_rows * n_cols)
        sx = np.bincount(b, weights=share * samples[k, 3], minlength=n_rows * n_cols)
        sy = np.bincount(b, weights=share * samples[k, 4], minlength=n_rows * n_cols)
        seen = np.bincount(np.unique(k * n_rows * n_cols + b) % (n_rows * n_cols), minlength=n_rows * n_cols)
    with np.errstate(invalid="ignore", divide="ignore"):
        vx, vy = sx / weight, sy / weight
    return {
        "samples": seen.reshape(n_rows, n_cols).astype(int),
        "vx": vx.reshape(n_rows, n_cols),
        "vy": vy.reshape(n_rows, n_cols),
        "area": weight.reshape(n_rows, n_cols),
        "bin_px": float(bin_px),
    }


def exact_field(sums: np.ndarray, pool: int = 1) -> dict:
    """The solver's mean velocity per bin from per-frame binned sums (frames, 3, rows, cols) (lbm.dispersed_velocity)
    summed over the frames given, bins pooled ``pool`` x ``pool``: ``nodes``, ``ux``, ``uy`` (lu/ts; NaN where none)."""
    total = np.asarray(sums, np.float64).sum(0)
    if pool > 1:
        _, n_rows, n_cols = total.shape
        total = np.pad(total, ((0, 0), (0, -n_rows % pool), (0, -n_cols % pool)))
        total = total.reshape(3, total.shape[1] // pool, pool, total.shape[2] // pool, pool).sum((2, 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"nodes": total[0], "ux": total[1] / total[0], "uy": total[2] / total[0]}


def velocity_metrics(
    rows, sums, frame_shape, steps_per_frame: int, bin_px: int, pool: int = 2, min_samples: int = MIN_SAMPLES
) -> dict:
    """Relative RMS difference of the tracked and exact fields (module docstring) on bins of ``bin_px * pool``.

    ``sums``: the frames file's /velocity (lbm.dispersed_velocity, bins of ``bin_px``), every frame; the
    exact side sums the frames that have tracked samples (the first and last cannot).
    """
    sums = np.asarray(sums)
    tracked = tracked_field(rows, frame_shape, bin_px * pool)
    n = len(sums)
    exact = exact_field(sums[1 : n - 1], pool) if n > 2 else exact_field(sums[:0], pool)
    h = min(tracked["vx"].shape[0], exact["ux"].shape[0])
    w = min(tracked["vx"].shape[1], exact["ux"].shape[1])
    tx, ty = tracked["vx"][:h, :w] / steps_per_frame, tracked["vy"][:h, :w] / steps_per_frame
    ex, ey = exact["ux"][:h, :w], exact["uy"][:h, :w]
    nodes = exact["nodes"][:h, :w]
    compared = (tracked["samples"][:h, :w] >= min_samples) & (nodes > 0)
    compared &= nodes >= MIN_COVERAGE * tracked["area"][:h, :w]
    diff = np.sum((tx - ex)[compared] ** 2 + (ty - ey)[compared] ** 2)
    norm = np.sum(ex[compared] ** 2 + ey[compared] ** 2)
    return {
        "relative_rms": float(np.sqrt(diff / norm)) if compared.any() and norm > 0 else None,
        "bins_compared": int(compared.sum()),
        "bins": int(h * w),
        "bin_px": int(bin_px * pool),
        "min_samples": min_samples,
        "mean_speed_lu_ts": float(np.mean(np.hypot(ex, ey)[compared])) if compared.any() else None,
        "_fields": {"tracked": (tx, ty, compared), "exact": (ex, ey)},
    }


def events_along(xs, width: float, bin_px: float) -> np.ndarray:
    """Counts of events per streamwise bin of ``bin_px`` px over a channel ``width`` px long (x positions)."""
    n_bins = max(1, -(-int(width) // int(bin_px)))
    b = np.clip(np.floor((np.asarray(xs, float) + 0.5) / bin_px).astype(int), 0, n_bins - 1)
    return np.bincount(b, minlength=n_bins)

"""Figures of the report (PNG), drawn on matplotlib Figure objects.

No pyplot and no global backend: the figures render to files with Agg
whatever backend the user's session has (a notebook's inline plots keep
working after an import of the pipelines).
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from .physics_metrics import with_centroids


def id_colour(track_id: int):
    """A stable colour per id (RGB floats in [0, 1])."""
    return matplotlib.colormaps["tab20"](int(track_id) * 7 % 20)[:3]


def _save(fig, path, dpi):
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)


def _frame_axes(ax, frame):
    ax.imshow(frame, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
    ax.set_xlim(-0.5, frame.shape[1] - 0.5)
    ax.set_ylim(frame.shape[0] - 0.5, -0.5)
    ax.set_xticks([])
    ax.set_yticks([])


def snapshot(frame, rows, path, title=""):
    """One frame with its tracked boxes and ids (rows: frame, id, x, y, w, h, ...)."""
    h, w = frame.shape
    fig = Figure(figsize=(9, 9 * h / w + 0.4))
    ax = fig.subplots()
    _frame_axes(ax, frame)
    for r in rows:
        c = id_colour(r[1])
        ax.add_patch(Rectangle((r[2], r[3]), r[4], r[5], fill=False, ec=c, lw=1.2))
        ax.text(r[2], r[3] - 1, str(int(r[1])), color=c, fontsize=6, va="bottom")
    ax.set_title(title, fontsize=9)
    _save(fig, path, 120)


def trajectories(background, tracks, truth_rows, path):
    """Trajectories of the tracks' centroids coloured by id: tracker (left/top) beside the ground truth.

    tracks: rows (frame, id, x, y, w, h, conf[, cx, cy]); truth_rows: (frame, id, cx, cy).
    """
    h, w = background.shape
    wide = w / h > 2
    fig = Figure(figsize=(9, 2 * 9 * h / w * 1.12 + 0.7) if wide else (12, 6 * h / w * 1.12 + 0.6))
    axes = fig.subplots(2 if wide else 1, 1 if wide else 2)
    tracks = with_centroids(tracks)
    panels = (
        (axes[0], "tracker (DeepSORT on YOLO detections)", tracks[:, 1], tracks[:, 0], tracks[:, 7], tracks[:, 8]),
        (
            axes[1],
            "ground truth (solver's phase field)",
            truth_rows[:, 1],
            truth_rows[:, 0],
            truth_rows[:, 2],
            truth_rows[:, 3],
        ),
    )
    for ax, title, ids, fr, x, y in panels:
        _frame_axes(ax, (background * 0.35).astype(np.uint8))
        for i in np.unique(ids):
            sel = ids == i
            o = np.argsort(fr[sel])
            ax.plot(x[sel][o], y[sel][o], "-", lw=0.9, color=id_colour(i))
        ax.set_title(f"{title}: {len(np.unique(ids))} ids", fontsize=9)
    _save(fig, path, 120)


def counts(n_truth, n_detected, n_tracked, path):
    """Droplets per frame: the truth (None where there is none), detected and tracked."""
    fig = Figure(figsize=(7, 3))
    ax = fig.subplots()
    f = np.arange(len(n_detected))
    if n_truth is not None:
        ax.plot(f, n_truth, "k-", lw=1.5, label="ground truth")
    ax.plot(f, n_detected, "-", lw=1, label="detected")
    ax.plot(f, n_tracked, "--", lw=1, label="tracked (confirmed)")
    ax.set_xlabel("frame")
    ax.set_ylabel("droplets")
    ax.legend(fontsize=8)
    _save(fig, path, 110)


def centroid_histogram(errors, target, path):
    fig = Figure(figsize=(5, 3))
    ax = fig.subplots()
    if len(errors):
        ax.hist(errors, bins=np.linspace(0, max(errors.max(), target * 1.5), 40), color="C0")
    ax.axvline(target, color="C3", ls="--", lw=1, label=f"target RMSE {target:g} px")
    ax.set_xlabel("|measured centroid - exact centroid| (px)")
    ax.set_ylabel("matches")
    ax.legend(fontsize=8)
    _save(fig, path, 110)


def positions_in_time(tracks, truth_rows, path):
    """Streamwise position of every droplet against frame: tracks (coloured) over the exact centroids (black)."""
    tracks = with_centroids(tracks)
    fig = Figure(figsize=(7, 3.6))
    ax = fig.subplots()
    for i in np.unique(truth_rows[:, 1]):
        sel = truth_rows[:, 1] == i
        o = np.argsort(truth_rows[sel, 0])
        ax.plot(truth_rows[sel, 0][o], truth_rows[sel, 2][o], "-", color="k", lw=2.2, alpha=0.35)
    for i in np.unique(tracks[:, 1]):
        sel = tracks[:, 1] == i
        o = np.argsort(tracks[sel, 0])
        ax.plot(tracks[sel, 0][o], tracks[sel, 7][o], "-", lw=0.9, color=id_colour(i))
    ax.set_xlabel("frame")
    ax.set_ylabel("x (px)")
    ax.set_title("x against time: tracks (coloured by id) over the exact centroids (grey)", fontsize=9)
    _save(fig, path, 110)


def tracks_over(background, tracks, path, title=""):
    """Each track's centroids (rows: frame, id, x, y, w, h, conf, cx, cy) over a dimmed frame, coloured by id."""
    h, w = background.shape
    fig = Figure(figsize=(9, 9 * h / w + 0.5))
    ax = fig.subplots()
    _frame_axes(ax, (background * 0.45).astype(np.uint8))
    tracks = with_centroids(tracks)
    for i in np.unique(tracks[:, 1]):
        sel = tracks[:, 1] == i
        o = np.argsort(tracks[sel, 0])
        ax.plot(tracks[sel, 7][o], tracks[sel, 8][o], "-", lw=1.0, color=id_colour(i))
    ax.set_title(title, fontsize=9)
    _save(fig, path, 120)


def size_distribution(diameters, unit, path):
    """Histogram of the droplets' diameters (one value per track: its median)."""
    fig = Figure(figsize=(5, 3))
    ax = fig.subplots()
    d = np.asarray(diameters, float)
    if len(d):
        ax.hist(d, bins=min(40, max(5, len(d) // 3)), color="C0")
        ax.axvline(np.median(d), color="C3", ls="--", lw=1, label=f"median {np.median(d):.3g} {unit}")
        ax.legend(fontsize=8)
    ax.set_xlabel(f"droplet diameter ({unit})")
    ax.set_ylabel("tracks")
    _save(fig, path, 110)


def areas_over_time(tracked, path, truth=None, unit="px²", ks=None):
    """The droplet areas over the frames (median and 10-90 % band) and their distribution functions.

    ``tracked`` and ``truth``: (frames, areas) pairs of arrays; ``truth`` None for frames without one.
    """
    fig = Figure(figsize=(10, 3.2))
    over, cdf = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    sides = [("tracks", "C0", tracked)] + ([("solver (phi > 0 nodes)", "C3", truth)] if truth is not None else [])
    for label, colour, (frames, areas) in sides:
        frames, areas = np.asarray(frames, int), np.asarray(areas, float)
        if not len(areas):
            continue
        ks_ = np.unique(frames)
        q = np.array([np.percentile(areas[frames == k], [10, 50, 90]) for k in ks_])
        over.fill_between(ks_, q[:, 0], q[:, 2], color=colour, alpha=0.2, lw=0)
        over.plot(ks_, q[:, 1], color=colour, lw=1.2, label=f"{label}: median, 10-90 %")
        a = np.sort(areas)
        cdf.step(a, np.arange(1, len(a) + 1) / len(a), where="post", color=colour, lw=1.2, label=label)
    over.set_xlabel("frame")
    over.set_ylabel(f"droplet area ({unit})")
    over.legend(fontsize=7)
    cdf.set_xlabel(f"droplet area ({unit})")
    cdf.set_ylabel("share of droplet-frames")
    cdf.set_title("distribution over all frames" + (f": KS distance {ks:.3f}" if ks is not None else ""), fontsize=9)
    for ax in (over, cdf):
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    _save(fig, path, 110)


def event_timeline(true_events, found_events, n_frames, path):
    """Break-ups, merges and births along the frames: the solver's (open markers, above) and those found
    from the tracks (crosses, below), one row per kind. Each event: (frame, kind)."""
    kinds = ("breakup", "merge", "birth")
    fig = Figure(figsize=(10, 2.8))
    ax = fig.subplots()
    for row, kind in enumerate(kinds):
        for events, dy, style in ((true_events, 0.15, "o"), (found_events, -0.15, "x")):
            f = [e[0] for e in events if e[1] == kind]
            if f:
                ax.plot(
                    f, np.full(len(f), row + dy), style, ms=6, color=f"C{row}", mfc="none" if style == "o" else None
                )
    ax.set_yticks(range(len(kinds)), [f"{k}\n(o solver, x tracks)" for k in kinds], fontsize=7)
    ax.set_ylim(-0.6, len(kinds) - 0.4)
    ax.set_xlim(-1, n_frames)
    ax.set_xlabel("frame")
    ax.grid(alpha=0.3, axis="x")
    _save(fig, path, 110)


def velocity_field(background, fields, bin_px: float, path, unit="px/frame"):
    """The mean velocity per bin as arrows over a frame, one panel per field.

    ``fields``: [(title, vx, vy, shown)], each (rows, cols) per bin of ``bin_px`` px, ``shown`` a boolean
    mask of the bins to draw (the compared ones); arrows of all panels share one scale.
    """
    h, w = background.shape
    fig = Figure(figsize=(10, len(fields) * (10 * h / w + 0.5)))
    axes = np.atleast_1d(fig.subplots(len(fields), 1))
    speeds = [np.hypot(vx, vy)[shown] for _, vx, vy, shown in fields]
    top = max((float(np.nanmax(s)) for s in speeds if s.size), default=1.0) or 1.0
    for ax, (title, vx, vy, shown) in zip(axes, fields):
        ax.imshow(background, cmap="gray", vmin=0, vmax=255, interpolation="nearest", alpha=0.5)
        rows, cols = np.nonzero(shown)
        x, y = (cols + 0.5) * bin_px - 0.5, (rows + 0.5) * bin_px - 0.5
        u, v = vx[rows, cols], vy[rows, cols]
        q = ax.quiver(x, y, u, v, np.hypot(u, v), cmap="viridis", clim=(0, top), angles="xy",
                      scale_units="xy", scale=top / (0.9 * bin_px), width=0.003)  # fmt: skip
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{title} ({len(u)} bins of {bin_px:g} px)", fontsize=9)
        fig.colorbar(q, ax=ax, fraction=0.025, pad=0.01).set_label(f"speed ({unit})", fontsize=7)
    _save(fig, path, 110)


def events_along(counts, bin_px: float, n_frames: int, path):
    """Break-ups and merges per streamwise bin and 100 frames. ``counts``: {label: (kind, per-bin counts)}."""
    fig = Figure(figsize=(10, 2.8))
    ax = fig.subplots()
    styles = {"solver": ("-", "o"), "tracks": ("--", "x")}
    for label, (kind, c) in counts.items():
        x = (np.arange(len(c)) + 0.5) * bin_px
        line, marker = styles.get(label.split()[0], ("-", "."))
        colour = "C0" if kind == "breakup" else "C1"
        ax.plot(x, 100.0 * np.asarray(c) / max(1, n_frames), line, marker=marker, color=colour, label=label, ms=5)
    ax.set_xlabel("x (px, downstream)")
    ax.set_ylabel("events per 100 frames")
    ax.legend(fontsize=7, ncol=4)
    ax.grid(alpha=0.3)
    _save(fig, path, 110)


def event_snapshots(frames, tracks, events, path, kinds=("breakup", "merge")) -> bool:
    """One break-up and one merge found, each as the frame before it and the frame of it, cropped round
    the event, with the tracks' boxes and ids. ``frames``: indexable grey frames; ``tracks``: rows (frame,
    id, x, y, w, h, ...); ``events``: vision.track.lineage.Event. False (no file) where neither was found."""
    shown = [next((e for e in events if e.kind == k), None) for k in kinds]
    shown = [e for e in shown if e is not None]
    if not shown:
        return False
    tracks = np.asarray(tracks, float).reshape(len(tracks), -1) if len(tracks) else np.zeros((0, 9))
    fig = Figure(figsize=(7, 3.3 * len(shown)))
    axes = np.asarray(fig.subplots(len(shown), 2, squeeze=False))
    for row, e in zip(axes, shown):
        ids = set(e.parents) | set(e.children)
        near = tracks[np.isin(tracks[:, 1], list(ids))]
        size = max(float(np.max(near[:, 4:6])) if len(near) else 20.0, 20.0)
        for ax, k, when in ((row[0], e.frame - 1, "before"), (row[1], e.frame, "at")):
            frame = np.asarray(frames[max(0, k)])
            h, w = frame.shape
            x0, x1 = int(max(0, e.x - 2.5 * size)), int(min(w, e.x + 2.5 * size))
            y0, y1 = int(max(0, e.y - 2.5 * size)), int(min(h, e.y + 2.5 * size))
            ax.imshow(frame[y0:y1, x0:x1], cmap="gray", extent=(x0 - 0.5, x1 - 0.5, y1 - 0.5, y0 - 0.5))
            for r in tracks[(tracks[:, 0] == k) & np.isin(tracks[:, 1], list(ids))]:
                c = id_colour(r[1])
                ax.add_patch(Rectangle((r[2], r[3]), r[4], r[5], fill=False, ec=c, lw=1.5))
                ax.text(r[2], r[3] - 1, str(int(r[1])), color=c, fontsize=8, va="bottom")
            ax.set_xticks([])
            ax.set_yticks([])
            side = e.parents if when == "before" else e.children
            ax.set_title(f"{e.kind} {when}: frame {k}, tracks {', '.join(map(str, side))}", fontsize=8)
    _save(fig, path, 110)
    return True

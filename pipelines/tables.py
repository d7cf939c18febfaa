"""Detections and tracks as pandas tables in the field's column names (trackpy's ``frame, particle, x, y``).

One row per droplet per frame. Columns, all in input pixels and frames:

=============  ==============================================================================
frame          0-based frame index
particle       track id (tracks only; trackpy's name)
x, y           position: the droplet's centroid measured in the frame (tracks), the box centre
               (detections); x to the right, y down, px
size           radius of gyration of a uniform ellipse filling the box, sqrt(w^2 + h^2) / 4 px
               (trackpy's ``size`` is a radius of gyration too; a disc of diameter D has D / 2.83)
mass           integrated contrast over the box's inscribed ellipse: sum of (grey - frame median),
               sign-flipped for dark droplets, grey levels x px (trackpy's ``mass``); NaN without frames
w, h           box width and height, px
box_x, box_y   the box's top-left corner, px
diameter       sqrt(w h), the box's equivalent diameter, px
area           pi w h / 4, the inscribed ellipse's area, px^2
confidence     the detector's score (the segmentation's: its shape score)
vx, vy         velocity along the track, px / frame (central differences; NaN for one-row tracks)
=============  ==============================================================================

With ``um_per_px``: ``x_um, y_um, diameter_um, area_um2``; with ``fps``: ``t_s``;
with both: ``vx_um_s, vy_um_s``. The calibration is kept in ``DataFrame.attrs``.
"""

from __future__ import annotations

import numpy as np

#: every table's columns, in order (calibrated ones follow)
DETECTION_COLUMNS = ("frame", "x", "y", "size", "mass", "w", "h", "box_x", "box_y", "diameter", "area", "confidence")
TRACK_COLUMNS = DETECTION_COLUMNS[:1] + ("particle",) + DETECTION_COLUMNS[1:] + ("vx", "vy")


def _frame(box_x, box_y, w, h, **columns):
    import pandas as pd

    w, h = np.asarray(w, float), np.asarray(h, float)
    df = pd.DataFrame(columns)
    df["size"] = np.hypot(w, h) / 4.0
    df["w"], df["h"], df["box_x"], df["box_y"] = w, h, np.asarray(box_x, float), np.asarray(box_y, float)
    df["diameter"] = np.sqrt(w * h)
    df["area"] = np.pi * w * h / 4.0
    return df


def detections_table(detections, frames=None, dark=False, um_per_px=None, fps=None):
    """Per-frame (N, 5) arrays (x, y, w, h, confidence; top-left boxes, px) -> DataFrame (DETECTION_COLUMNS).

    ``frames``: the frames they were found in (an iterable, for ``mass``); ``dark``: droplets darker than
    their surroundings.
    """
    d = [np.asarray(a, float).reshape(-1, 5) for a in detections]
    frame = np.concatenate([np.full(len(a), k) for k, a in enumerate(d)] + [np.zeros(0, int)]).astype(int)
    a = np.concatenate(d + [np.zeros((0, 5))])
    df = _frame(a[:, 0], a[:, 1], a[:, 2], a[:, 3], frame=frame, x=a[:, 0] + a[:, 2] / 2, y=a[:, 1] + a[:, 3] / 2)
    df["confidence"] = a[:, 4]
    df["mass"] = droplet_mass(frames, df, dark) if frames is not None else np.nan
    return calibrated(df[list(DETECTION_COLUMNS)], um_per_px, fps)


def tracks_table(rows, frames=None, dark=False, um_per_px=None, fps=None):
    """Track rows (pipelines.tracking_stage.COLUMNS) -> DataFrame (TRACK_COLUMNS), sorted by frame then particle."""
    r = np.asarray(rows, float).reshape(-1, 9)
    r = r[np.lexsort((r[:, 1], r[:, 0]))]
    df = _frame(r[:, 2], r[:, 3], r[:, 4], r[:, 5], frame=r[:, 0].astype(int), particle=r[:, 1].astype(int))
    df["x"], df["y"], df["confidence"] = r[:, 7], r[:, 8], r[:, 6]
    df["mass"] = droplet_mass(frames, df, dark) if frames is not None else np.nan
    df["vx"], df["vy"] = velocities(df)
    return calibrated(df[list(TRACK_COLUMNS)], um_per_px, fps)


def velocities(df) -> tuple[np.ndarray, np.ndarray]:
    """(vx, vy) px / frame of each row along its track: central differences over the frames it was seen in."""
    vx, vy = np.full(len(df), np.nan), np.full(len(df), np.nan)
    for _, idx in df.groupby("particle").indices.items():
        idx = idx[np.argsort(df["frame"].to_numpy()[idx], kind="stable")]
        if len(idx) < 2:
            continue
        t = df["frame"].to_numpy(float)[idx]
        vx[idx] = np.gradient(df["x"].to_numpy(float)[idx], t)
        vy[idx] = np.gradient(df["y"].to_numpy(float)[idx], t)
    return vx, vy


def calibrated(df, um_per_px=None, fps=None):
    """``df`` with the µm and s columns of the calibration added (module docstring), recorded in ``df.attrs``."""
    df = df.reset_index(drop=True)
    if um_per_px is not None:
        df["x_um"], df["y_um"] = df["x"] * um_per_px, df["y"] * um_per_px
        df["diameter_um"], df["area_um2"] = df["diameter"] * um_per_px, df["area"] * um_per_px**2
    if fps is not None:
        df["t_s"] = df["frame"] / fps
    if um_per_px is not None and fps is not None and "vx" in df:
        df["vx_um_s"], df["vy_um_s"] = df["vx"] * um_per_px * fps, df["vy"] * um_per_px * fps
    df.attrs.update(um_per_px=um_per_px, fps=fps)
    return df


def droplet_mass(frames, df, dark=False) -> np.ndarray:
    """Integrated contrast of each row's inscribed ellipse in its frame (grey levels x px); ``frames`` iterable."""
    mass = np.full(len(df), np.nan)
    by_frame = df.groupby("frame").indices
    for k, image in enumerate(frames):
        idx = by_frame.get(k)
        if idx is None:
            continue
        image = np.asarray(image, float)
        contrast = (np.median(image) - image) if dark else (image - np.median(image))
        ny, nx = image.shape
        for i in idx:
            x0, y0 = df["box_x"].iat[i], df["box_y"].iat[i]
            w, h = df["w"].iat[i], df["h"].iat[i]
            c0, r0 = max(0, int(np.floor(x0))), max(0, int(np.floor(y0)))
            c1, r1 = min(nx, int(np.ceil(x0 + w))), min(ny, int(np.ceil(y0 + h)))
            if c1 <= c0 or r1 <= r0:
                mass[i] = 0.0
                continue
            yy, xx = np.mgrid[r0:r1, c0:c1] + 0.5
            inside = ((xx - x0 - w / 2) / (w / 2)) ** 2 + ((yy - y0 - h / 2) / (h / 2)) ** 2 <= 1
            mass[i] = float(contrast[r0:r1, c0:c1][inside].sum())
    return mass


def rows_of(tracks) -> np.ndarray:
    """A tracks DataFrame (TRACK_COLUMNS) -> (N, 9) rows (frame, particle, box_x, box_y, w, h, confidence, x, y)."""
    missing = [c for c in ("frame", "particle", "box_x", "box_y", "w", "h", "x", "y") if c not in tracks]
    if missing:
        raise ValueError(f"tracks table lacks the column(s) {', '.join(missing)} (lbtrack.track's table has them)")
    conf = tracks["confidence"] if "confidence" in tracks else np.ones(len(tracks))
    cols = [tracks[c] for c in ("frame", "particle", "box_x", "box_y", "w", "h")] + [conf, tracks["x"], tracks["y"]]
    return np.stack([np.asarray(c, float) for c in cols], 1).reshape(-1, 9)


def boxes_of(detections) -> list[np.ndarray]:
    """A detections DataFrame -> per-frame (N, 5) arrays (x, y, w, h, confidence), frames 0..max.

    Boxes from ``box_x, box_y, w, h``; or centred on ``x, y`` with ``w, h``; or, for a table of features
    from another tool (trackpy's ``x, y, size``), discs of diameter 2 sqrt(2) ``size``.
    """
    if not {"frame", "x", "y"} <= set(detections.columns) and not {"frame", "box_x", "box_y"} <= set(detections):
        raise ValueError("detections need the columns frame, x, y (and w, h or size)")
    frame = np.asarray(detections["frame"])
    if len(frame) and (np.any(frame < 0) or not np.all(np.equal(np.mod(frame, 1), 0))):
        raise ValueError("detections' frame column must hold integers >= 0")
    if {"w", "h"} <= set(detections):
        w, h = np.asarray(detections["w"], float), np.asarray(detections["h"], float)
    elif "size" in detections:
        w = h = 2 * np.sqrt(2) * np.asarray(detections["size"], float)
    else:
        raise ValueError("detections need w, h (box size, px) or size (radius of gyration, px)")
    if {"box_x", "box_y"} <= set(detections):
        x0, y0 = np.asarray(detections["box_x"], float), np.asarray(detections["box_y"], float)
    else:
        x0, y0 = np.asarray(detections["x"], float) - w / 2, np.asarray(detections["y"], float) - h / 2
    conf = np.asarray(detections["confidence"], float) if "confidence" in detections else np.ones(len(w))
    a = np.stack([x0, y0, w, h, conf], 1).reshape(-1, 5)
    if not np.all(np.isfinite(a)) or np.any(a[:, 2:4] <= 0):
        raise ValueError("detections must have finite positions and positive sizes")
    n = int(frame.max()) + 1 if len(frame) else 0
    return [a[frame == k] for k in range(n)]


def write_table(df, path) -> None:
    """A table as CSV (floats to 4 decimals; what spreadsheets, trackpy and pandas read)."""
    df.to_csv(path, index=False, float_format="%.4f")

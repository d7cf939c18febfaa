"""report.html of ``pipelines.track``: what was found in frames without ground truth, for a reader to look at.

The pipelines' report less its truth sections: how the frames were read
(look, droplet size, scale, calibration), a snapshot with the tracks' ids,
the trajectories, droplets per frame and the size distribution, and a table
of the tracks. Figures are PNG files beside the page and embedded in it.
"""

from __future__ import annotations

import html
import itertools
import pathlib

import numpy as np

from . import figures
from .report import STYLE, _fmt, _img, _table

#: tracks shorter than this (frames) are counted apart in the summary: a droplet seen in passing, or a false find
SHORT_TRACK = 5
#: the velocity field's bins: twice the median droplet, at least this many px; drawn where this many
#: droplet-frames cover a bin, and only where at least FIELD_MIN_BINS bins are (one bin is no field: a
#: droplet as large as the frame, whose speed the summary gives)
FIELD_MIN_BIN_PX = 25
FIELD_SAMPLES = 5
FIELD_MIN_BINS = 2


def track_figures(out: pathlib.Path, source, rows: np.ndarray, detections, table, areas=None, events=()) -> dict:
    """Draw the figures into ``out``; return {name: png path}. ``areas``: each row's droplet area (px^2,
    pipelines.size_distribution.tracked_areas), for the areas over time; ``events``: the break-ups and
    merges found (pipelines.lineage_stage), a snapshot of one of each kind."""
    n = len(detections)
    n_tracked = np.bincount(rows[:, 0].astype(int), minlength=n) if len(rows) else np.zeros(n, int)
    snap_k = int(np.argmax(n_tracked)) if len(rows) else 0  # the frame where most droplets are tracked
    frame = next(itertools.islice(iter(source), snap_k, None))
    figs = {name: out / f"{name}.png" for name in ("snapshot", "trajectories", "counts", "sizes")}
    figures.snapshot(frame, rows[rows[:, 0] == snap_k], figs["snapshot"], f"frame {snap_k}: tracked droplets, ids")
    figures.tracks_over(frame, rows, figs["trajectories"], f"{len(np.unique(rows[:, 1]))} tracks over frame {snap_k}")
    figures.counts(None, [len(d) for d in detections], n_tracked, figs["counts"])
    calibrated = "diameter_um" in table
    per_track = table.groupby("particle")["diameter_um" if calibrated else "diameter"].median()
    figures.size_distribution(per_track.to_numpy(), "µm" if calibrated else "px", figs["sizes"])
    if areas is not None and len(rows):
        from .size_distribution import uncut

        keep = uncut(rows, source.shape[:2])
        figs["areas"] = out / "areas.png"
        figures.areas_over_time((rows[keep, 0], np.asarray(areas)[keep]), figs["areas"])
    first = [next((e for e in events if e.kind == k), None) for k in ("breakup", "merge")]
    wanted = {k for e in first if e is not None for k in (max(0, e.frame - 1), e.frame)}
    if wanted:  # the frames the snapshots show, read in one pass
        frames = {k: f for k, f in enumerate(itertools.islice(iter(source), max(wanted) + 1)) if k in wanted}
        if figures.event_snapshots(frames, rows, [e for e in first if e is not None], out / "event_snapshots.png"):
            figs["event_snapshots"] = out / "event_snapshots.png"
    field = _velocity_field(rows, source.shape[:2])
    if field is not None:
        um, fps = table.attrs.get("um_per_px"), table.attrs.get("fps")
        scale, unit = (um * fps, "µm/s") if um and fps else (1.0, "px/frame")
        figs["velocity"] = out / "velocity_field.png"
        shown = field["samples"] >= FIELD_SAMPLES
        figures.velocity_field(
            frame, [("mean velocity from the tracks", field["vx"] * scale, field["vy"] * scale, shown)],
            field["bin_px"], figs["velocity"], unit=unit,
        )  # fmt: skip
    return figs


def _velocity_field(rows: np.ndarray, frame_shape) -> dict | None:
    """The tracks' mean velocity per bin of twice the median droplet (pipelines.velocity_field), or None where
    fewer than FIELD_MIN_BINS bins have FIELD_SAMPLES droplet-frames."""
    from vision.detect.scale import median_size

    from .velocity_field import tracked_field

    if not len(rows):
        return None
    field = tracked_field(rows, frame_shape, max(FIELD_MIN_BIN_PX, round(2 * median_size(rows[:, 2:6]))))
    return field if (field["samples"] >= FIELD_SAMPLES).sum() >= FIELD_MIN_BINS else None


def write_track_report(path, summary: dict, table, figs: dict) -> pathlib.Path:
    """Write report.html from track.json's ``summary``, the trajectories table and the figures."""
    lengths = table.groupby("particle").size() if len(table) else table.iloc[:0]
    um, fps = summary.get("um_per_px"), summary.get("fps")
    speed = np.hypot(table["vx"], table["vy"]).groupby(table["particle"]).median() if len(table) else lengths
    unit = "px / frame"
    if um and fps:
        speed, unit = speed * um * fps, "µm / s"
    settings = [
        ("input", html.escape(f"{summary['input']} ({summary['input_kind']})")),
        ("frames", f"{summary['frames']} of {summary['frame_size'][0]} x {summary['frame_size'][1]} px"),
        ("read by", html.escape(str(summary["detector"]))),
        ("droplet size", f"{summary['droplet_size_px']:.1f} px ({html.escape(summary['droplet_size_from'])})"),
        ("detected at scale", _fmt(summary["scale"])),
        ("droplets darker than their surroundings", "yes" if summary["dark_droplets"] else "no"),
        ("network and segmentation agree (F1)", _fmt(summary.get("agreement"))),
        ("calibration", f"{_fmt(um)} µm / px, {_fmt(fps)} frames / s" if um or fps else "none (px and frames)"),
        ("association", html.escape(str(summary["association"]))),
        (
            "speed",
            f"detect {_fmt(summary['detect_fps'])} fps, track {_fmt(summary['track_fps'])} fps "
            f"({html.escape(str(summary['backend']))}, {html.escape(str(summary['device']))})",
        ),
    ]
    found = [
        ("detections", summary["detections"]),
        ("tracks", summary["tracks"]),
        ("break-ups / merges found (events.csv)", f"{summary['breakups']} / {summary['merges']}"),
        (f"tracks of at least {SHORT_TRACK} frames", int((lengths >= SHORT_TRACK).sum())),
        ("median track length (frames)", _fmt(float(lengths.median())) if len(lengths) else "n/a"),
        (
            "droplets per frame (median tracked)",
            _fmt(float(np.median(table.groupby("frame").size()))) if len(table) else "0",
        ),
        (f"median droplet speed ({unit})", _fmt(float(speed.median())) if len(speed) else "n/a"),
    ]
    s = [
        "<!doctype html><html><head><meta charset='utf-8'><title>lbtrack: tracks</title>"
        f"<style>{STYLE}</style></head><body>",
        f"<h1>lbtrack tracks: {html.escape(pathlib.Path(summary['input']).name)}</h1>",
        "<p>Droplets detected and linked into tracks, without ground truth: what is shown is what was found. "
        "The table of every droplet in every frame is <a href='trajectories.csv'>trajectories.csv</a> "
        "(trackpy's columns).</p>",
        "<h2>How the frames were read</h2>",
        _table(["", ""], settings),
        "<h2>What was found</h2>",
        _table(["", ""], [(k, _fmt(v) if not isinstance(v, str) else v) for k, v in found]),
        "<h2>Snapshot</h2>" + _img(figs["snapshot"]),
        "<h2>Trajectories</h2><p>The centroid of each track, measured in the frame inside its box, "
        "coloured by id.</p>" + _img(figs["trajectories"]),
    ]
    if (pathlib.Path(path).parent / "video.mp4").exists():
        s.append(
            "<p>Video: <a href='video.mp4'>video.mp4</a> (boxes, ids, trailing trajectories).</p>"
            "<video src='video.mp4' controls muted style='max-width:100%'></video>"
        )
    s += [
        "<h2>Droplets per frame</h2>" + _img(figs["counts"]),
        "<h2>Sizes</h2><p>Each track's median diameter (the square root of its box's area).</p>" + _img(figs["sizes"]),
        (
            "<p>The droplets' areas frame by frame (measured in the frame by the solver's labelling rule where the "
            "network read the frames in the solver's look, else the box's inscribed ellipse; droplets cut by the "
            "frame's border left out).</p>" + _img(figs["areas"])
            if "areas" in figs
            else ""
        ),
        (
            "<h2>Break-ups and merges</h2><p>One of each kind found (<code>events.csv</code>), the frame before "
            "and the frame of it.</p>" + _img(figs["event_snapshots"])
            if "event_snapshots" in figs
            else ""
        ),
        (
            "<h2>Velocity field</h2><p>The droplets' mean velocity per bin (central differences of the tracked "
            "centroids, each droplet spread over the bins its ellipse covers), where at least "
            f"{FIELD_SAMPLES} droplet-frames cover a bin.</p>" + _img(figs["velocity"])
            if "velocity" in figs
            else ""
        ),
        "</body></html>",
    ]
    path = pathlib.Path(path)
    path.write_text("\n".join(s))
    return path

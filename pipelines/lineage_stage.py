"""Lineage stage: births, break-ups and merges found from the frames and the tracks, into events.csv and
res_track.txt.

events.csv rows: frame (the children's first), kind (birth, breakup, merge), parents and children (track
ids joined by spaces), x, y (px); res_track.txt: the Cell Tracking Challenge's lineage (label, first
frame, last frame, parent label; 0 none), which napari, btrack and the cell-tracking tools read.

Frames in the solver's look are read region by region (vision.track.region_lineage: the measured
droplets' overlap from frame to frame); camera frames, whose grey levels are no phase fraction, by the
tracks alone (vision.track.lineage).
"""

from __future__ import annotations

import pathlib

from .atomic import replaced_atomically


def write_lineage(out: pathlib.Path, rows, n_frames: int, areas=None, regions=None) -> list:
    """The events into events.csv and res_track.txt; returned, sorted by frame.

    ``areas``: each row's droplet area measured in its frame (pipelines.size_distribution.tracked_areas);
    ``regions``: the frames' vision.track.region_lineage.RegionLineage, fed in the same pass, or None to
    read the events from the tracks alone.
    """
    from vision.track.lineage import find_births, find_events, lineage_segments, write_events, write_res_track

    if regions is not None:
        events, _ = regions.events({int(r[1]) for r in rows})
    else:
        found = find_events(rows, n_frames, areas)
        events = sorted([*found, *find_births(rows, found)], key=lambda e: (e.frame, e.kind, e.parents))
    with replaced_atomically(out / "events.csv", out / "res_track.txt") as (ev, ctc):
        write_events(ev, events)
        write_res_track(ctc, lineage_segments(rows, events))
    return events

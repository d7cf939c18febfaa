"""Lineage stage: break-ups and merges found from the tracks, into events.csv and res_track.txt.

events.csv rows: frame (the children's first), kind (breakup, merge), parents and children (track ids
joined by spaces), x, y (px); res_track.txt: the Cell Tracking Challenge's lineage (label, first
frame, last frame, parent label; 0 none), which napari, btrack and the cell-tracking tools read.
"""

from __future__ import annotations

import pathlib

from .atomic import replaced_atomically


def write_lineage(out: pathlib.Path, rows, n_frames: int, areas=None) -> list:
    """Break-ups and merges found from the tracks (vision.track.lineage) into events.csv and res_track.txt;
    ``areas``: each row's droplet area measured in its frame (pipelines.size_distribution.tracked_areas)."""
    from vision.track.lineage import find_events, lineage_segments, write_events, write_res_track

    events = find_events(rows, n_frames, areas)
    with replaced_atomically(out / "events.csv", out / "res_track.txt") as (ev, ctc):
        write_events(ev, events)
        write_res_track(ctc, lineage_segments(rows, events))
    return events

"""Break-ups and merges from the tracks alone (vision.track.lineage), their lineage file, and their score."""

import numpy as np

from vision.track.lineage import Event, find_births, find_events, lineage_segments, write_events, write_res_track


def _rows(track, frames, x0, vx, d, y=50.0):
    """Track rows (frame, id, x, y, w, h, conf, cx, cy) of a disc of diameter d moving at vx px/frame."""
    out = []
    for f in frames:
        cx = x0 + vx * f
        out.append((f, track, cx - d / 2, y - d / 2, d, d, 1.0, cx, y))
    return out


D, SPLIT = 20.0, 20.0 / np.sqrt(2)  # two children of diameter D / sqrt(2) hold the parent's area


def test_a_breakup_whose_parent_track_ends():
    rows = (
        _rows(1, range(10), 10, 2, D)
        + _rows(2, range(10, 20), 24, 2, SPLIT, 45)
        + _rows(3, range(10, 20), 24, 2, SPLIT, 55)
    )
    assert find_events(rows) == [Event(10, "breakup", (1,), (2, 3), 28.0, 50.0)]


def test_a_breakup_where_the_tracker_kept_the_parents_id():
    parent = [r for r in _rows(1, range(10), 10, 2, D)] + _rows(1, range(10, 20), 10, 2, SPLIT, 45)
    rows = parent + _rows(2, range(10, 20), 10, 2, SPLIT, 56)
    events = find_events(rows)
    assert [(e.frame, e.kind, e.parents, e.children) for e in events] == [(10, "breakup", (1,), (1, 2))]
    segments = lineage_segments(rows, events)
    assert sorted(segments) == [(1, 0, 9, 0), (2, 10, 19, 1), (3, 10, 19, 1)]  # track 1 cut: 3 is its second part


def test_a_merge_either_way():
    ended = (
        _rows(1, range(10), 10, 2, SPLIT, 45)
        + _rows(2, range(10), 10, 2, SPLIT, 55)
        + _rows(3, range(10, 20), 10, 2, D)
    )
    assert [(e.frame, e.kind, e.parents, e.children) for e in find_events(ended)] == [(10, "merge", (1, 2), (3,))]
    kept = (
        _rows(1, range(10), 10, 2, SPLIT, 45)
        + _rows(1, range(10, 20), 10, 2, D)
        + _rows(2, range(10), 10, 2, SPLIT, 56)
    )
    assert [(e.frame, e.kind, e.parents, e.children) for e in find_events(kept)] == [(10, "merge", (1, 2), (1,))]


def test_no_event_where_area_is_not_conserved_or_droplets_are_far_apart():
    # a droplet leaves, two unrelated ones enter far away; one droplet passes another of the same size
    rows = (
        _rows(1, range(10), 10, 2, D) + _rows(2, range(10, 20), 200, 2, SPLIT) + _rows(3, range(10, 20), 260, 2, SPLIT)
    )
    rows += _rows(4, range(20), 10, 3, D, 90) + _rows(5, range(20), 40, 1, D, 90)
    rows += (
        _rows(6, range(5), 10, 2, D, 140)
        + _rows(7, range(5, 20), 20, 2, D, 140)
        + _rows(8, range(5, 20), 20, 2, D, 150)
    )
    assert find_events(rows) == []  # 6 -> 7 + 8 would double the area


def test_events_and_lineage_files(tmp_path):
    rows = (
        _rows(1, range(10), 10, 2, D)
        + _rows(2, range(10, 20), 24, 2, SPLIT, 45)
        + _rows(3, range(10, 20), 24, 2, SPLIT, 55)
    )
    events = find_events(rows)
    write_events(tmp_path / "events.csv", events)
    write_res_track(tmp_path / "res_track.txt", lineage_segments(rows, events))
    assert (tmp_path / "events.csv").read_text().splitlines() == [
        "frame,kind,parents,children,x,y",
        "10,breakup,1,2 3,28.00,50.00",
    ]
    assert (tmp_path / "res_track.txt").read_text().splitlines() == ["1 0 9 0", "2 10 19 1", "3 10 19 1"]


def test_found_events_are_scored_against_the_solvers():
    from lbm.droplets import TRUTH_DTYPE
    from lbm.identity import EVENT_DTYPE
    from pipelines.event_metrics import event_scores

    truth = np.zeros(3, TRUTH_DTYPE)
    truth["frame"], truth["droplet_id"], truth["cx"], truth["cy"], truth["diameter"] = 9, 7, 28.0, 50.0, 20.0
    truth["frame"][1:], truth["droplet_id"][1:] = 10, [8, 9]
    events = np.array([(10, b"breakup", 7, b"8,9"), (30, b"merge", 12, b"10,11")], EVENT_DTYPE)
    # tracks 1, 2, 3 follow droplets 7, 8, 9 (frame, droplet, track)
    matches = np.array(
        [(f, 7, 1) for f in range(10)] + [(f, 8, 2) for f in range(10, 20)] + [(f, 9, 3) for f in range(10, 20)], float
    )
    right = [Event(10, "breakup", (1,), (2, 3), 28.0, 50.0)]
    s = event_scores(right, events, truth, matches)
    assert s["breakup"] == {"true": 1, "found": 1, "matched": 1, "precision": 1.0, "recall": 1.0, "F1": 1.0}
    assert s["merge"]["recall"] == 0.0 and s["merge"]["precision"] is None
    wrong_side = [Event(10, "breakup", (1,), (2,), 28.0, 50.0)]  # one child missing: not the true event
    late = [Event(13, "breakup", (1,), (2, 3), 28.0, 50.0)]  # three frames late
    far = [Event(10, "breakup", (1,), (2, 3), 70.0, 50.0)]  # two diameters away
    for found in (wrong_side, late, far):
        assert event_scores(found, events, truth, matches)["breakup"]["matched"] == 0


def test_empty_inputs():
    assert find_events([]) == []
    assert lineage_segments(np.zeros((0, 9)), []) == []
    assert lineage_segments([], []) == [] and find_births([], []) == []  # a video where nothing was tracked


def test_a_fragment_boxed_for_a_few_frames_is_no_breakup():
    """The detector boxes a piece of a droplet for three frames: the new track does not live MIN_LIFE rows."""
    parent = (
        _rows(1, range(10), 10, 2, D) + _rows(1, range(10, 13), 10, 2, SPLIT, 45) + _rows(1, range(13, 20), 10, 2, D)
    )
    rows = parent + _rows(2, range(10, 13), 10, 2, SPLIT, 56)
    assert find_events(rows) == []


def test_births_are_the_tracks_that_begin_as_no_events_child():

    rows = (
        _rows(1, range(10), 10, 2, D)
        + _rows(2, range(10, 20), 24, 2, SPLIT, 45)
        + _rows(3, range(10, 20), 24, 2, SPLIT, 55)
    )
    rows += _rows(4, range(5, 20), 0, 2, D, 120)  # enters at frame 5
    births = find_births(rows, find_events(rows))
    assert [(e.frame, e.kind, e.children) for e in births] == [(5, "birth", (4,))]


def test_a_parent_stretched_across_the_diagonal_is_read_by_its_measured_area():
    """A droplet pinching off lies along the box's diagonal: pi w h / 4 of its box is twice its area, so
    only the area measured in the frame conserves mass through the break-up (pipelines.size_distribution)."""
    rows, areas = [], []
    for f in range(20):  # the parent, 800 px^2, moving 5 px a frame; from frame 7 stretched, its box 45 px wide
        if f < 10:
            d = 32.0 if f < 7 else 45.0
            rows.append((f, 1, 5 * f - d / 2, 100 - d / 2, d, d, 1.0, 5 * f, 100.0))
            areas.append(800.0)
        else:  # the children: 580 px^2 keeps the id, 220 px^2 behind it; their centre of mass where the parent went
            for tid, x, area in ((1, 5 * f + 8.0, 580.0), (2, 5 * f - 580 * 8.0 / 220, 220.0)):
                d = 2 * np.sqrt(area / np.pi)
                rows.append((f, tid, x - d / 2, 100 - d / 2, d, d, 1.0, x, 100.0))
                areas.append(area)
    assert find_events(rows) == []  # the boxes say the parent lost two thirds of itself
    events = find_events(rows, areas=areas)
    assert [(e.frame, e.kind, e.parents, e.children) for e in events] == [(10, "breakup", (1,), (1, 2))]

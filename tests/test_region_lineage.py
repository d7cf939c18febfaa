"""Events read from the frames' droplet regions (vision.track.region_lineage) against the solver's own rule."""

import numpy as np
import pytest

from lbm.droplets import label_droplets
from lbm.flicker import settle_flicker
from lbm.identity import IdentityTracker
from lbm.phase_field import tanh_ellipse
from lbm.render import render_frame
from pipelines.tracking_stage import with_missed_droplets
from vision.track.centroid import MeasuredDroplets
from vision.track.region_lineage import RegionLineage, tracks_on

SHAPE = (80, 200)


def _field(*droplets):
    """phi of droplets (cx, cy, a, b): the union of their tanh profiles."""
    phi = -np.ones(SHAPE)
    for d in droplets:
        phi = np.maximum(phi, tanh_ellipse(SHAPE, *d))
    return phi


def _history():
    """Frames of an emulsion: A splits at frame 4, B and C merge at 8, D enters at 10, E's neck flickers (12-13)."""
    frames = []
    for k in range(16):
        x = 2.0 * k
        ds = []
        if k < 4:  # A: one droplet, stretched
            ds.append((40 + x, 20, 20, 8))
        else:  # ... its two children moving apart
            ds += [(28 + x - 2 * (k - 4), 20, 9, 9), (52 + x + 2 * (k - 4), 20, 9, 9)]
        if k < 8:  # B and C approach
            gap = 23 + 3 * (7 - k)
            ds += [(120 + x - gap / 2, 55, 9, 9), (120 + x + gap / 2, 55, 9, 9)]
        else:
            ds.append((120 + x, 55, 22, 10))
        if k >= 10:  # D enters at the left edge
            ds.append((4 + 3 * (k - 10), 60, 7, 7))
        if k in (12, 13):  # E: a dumbbell whose neck pinches for two frames
            ds += [(160, 20, 8, 8), (178, 20, 8, 8)]
        else:
            ds.append((169, 20, 17, 8))
        frames.append(_field(*ds))
    return frames


def _truth(phis):
    """The solver's events (settled) and each frame's labels and ids."""
    tracker, tables, events = IdentityTracker(), [], []
    for k, phi in enumerate(phis):
        labels, table = label_droplets(phi)
        events += list(tracker.update(k, labels, table))
        tables.append(table)
    truth = np.concatenate(tables)
    truth, settled, _ = settle_flicker(truth, np.array(events, dtype=events[0].dtype))
    return truth, settled


def _read(phis, truth, drop=()):
    """RegionLineage on the rendered frames, each measured droplet 'tracked' by the true droplet it is
    (its nearest centroid), except the true ids in ``drop``."""
    lineage = RegionLineage()
    for k, phi in enumerate(phis):
        m = MeasuredDroplets(render_frame(phi))
        g = truth[truth["frame"] == k]
        d = np.hypot(m.centroids[:, :1] - g["cx"][None], m.centroids[:, 1:] - g["cy"][None])
        ids = g["droplet_id"][np.argmin(d, axis=1)]
        lineage.add(k, m.all_labels(), np.where(np.isin(ids, drop), -1, ids), m.centroids, m.boxes)
    return lineage


def test_the_frames_hold_the_solvers_breakups_merges_and_births_and_not_its_flicker():
    phis = _history()
    truth, events = _truth(phis)
    expected = sorted(
        (int(e["frame"]), e["kind"].decode())
        for e in events
        if e["kind"] in (b"breakup", b"merge", b"birth") and e["frame"] > 0
    )
    assert [k for _, k in expected] == ["breakup", "merge", "birth"]  # the flicker at 12-13 settled away
    found, unnamed = _read(phis, truth).events()
    assert [(e.frame, e.kind) for e in found] == expected and unnamed == 0
    for e, t in zip(found, sorted((e for e in events if e["frame"] > 0), key=lambda e: e["frame"])):
        others = tuple(sorted(int(i) for i in t["other_ids"].decode().split(",") if i))
        own = (int(t["droplet_id"]),)
        parents, children = {"breakup": (own, others), "merge": (others, own), "birth": ((), own)}[e.kind]
        assert (e.parents, e.children) == (parents, children)


def test_a_neck_that_flickers_is_no_event_and_an_untracked_droplet_is_tracked_by_its_regions():
    phis = _history()
    truth, events = _truth(phis)
    lineage = _read(phis, truth)
    kinds = [k for _, k, _, _ in lineage.raw]
    assert kinds.count("breakup") == 2 and kinds.count("merge") == 2  # raw: the flicker's pair is there
    assert [e[1] for e in lineage.settled()].count("breakup") == 1
    child = int(events[events["kind"] == b"breakup"][0]["other_ids"].decode().split(",")[0])
    lineage = _read(phis, truth, drop=(child,))
    found, unnamed = lineage.events()
    assert "breakup" not in [e.kind for e in found] and unnamed == 1
    # ... until the regions track that droplet themselves: every frame of it, under a new id
    rows = lineage.track_untracked(set(truth["droplet_id"].tolist()) - {child}, 100)
    assert {r[1] for r in rows} == {100} and [r[0] for r in rows] == sorted(
        truth["frame"][truth["droplet_id"] == child]
    )
    found, unnamed = lineage.events()
    assert [(e.kind, len(e.children), 100 in e.children) for e in found if e.kind == "breakup"] == [
        ("breakup", 2, True)
    ]


def test_all_labels_is_the_solvers_labelling_with_its_debris():
    # a droplet with core-less blobs of phi > 0 beside it and far from it: the solver gives both to the
    # nearest core; all_labels the one within DEBRIS_REACH px
    def blob(x):
        return 1.4 * (tanh_ellipse(SHAPE, x, 40, 3, 3) + 1) / 2 - 1  # phi up to 0.4: no core

    phi = np.maximum(np.maximum(_field((60, 40, 12, 12)), blob(80)), blob(150))
    labels, table = label_droplets(phi)
    m = MeasuredDroplets(render_frame(phi))
    near, far = np.zeros(SHAPE, bool), np.zeros(SHAPE, bool)
    near[:, 74:90], far[:, 140:] = True, True
    assert (m.labels[near] > 0).sum() == 0 and (labels[near] > 0).sum() > 10  # the region rule leaves it out
    assert np.array_equal(m.all_labels()[~far] > 0, labels[~far] > 0)
    assert (m.all_labels()[far] > 0).sum() == 0 < (labels[far] > 0).sum()


def test_a_satellite_boxed_small_is_its_region_and_a_texture_region_is_not():
    phi = _field((60, 40, 12, 12), (100, 40, 5, 5), (160, 40, 30, 30))
    m = MeasuredDroplets(render_frame(phi))
    small = [97, 37, 6, 6]  # the detector's box on the satellite: IoU < 0.5 with its region's
    tiny = [158, 38, 4, 4]  # a box inside a region 50 times its area
    j = m.match_within(np.array([small, tiny]))
    assert j[0] >= 0 and m.centroids[j[0]][0] == pytest.approx(100, abs=0.1) and j[1] == -1
    assert m.match(np.array([small]))[0] == -1
    labels = m.all_labels()
    on = tracks_on(labels, np.full(len(m.areas), -1), [7], [[100.2, 40.1]])
    assert on[j[0]] == 7 and (on >= 0).sum() == 1


def test_missed_droplets_join_the_detections_but_not_the_border_or_the_covered():
    phi = _field((60, 40, 12, 12), (100, 40, 5, 5), (2, 40, 6, 6))
    m = MeasuredDroplets(render_frame(phi))
    det = np.array([[47.0, 27.0, 26.0, 26.0, 0.9]])  # the large droplet, detected
    out = with_missed_droplets(det, m)
    assert len(out) == 2 and out[1, 4] == 0.5 and out[1, 0] + out[1, 2] / 2 == pytest.approx(100, abs=0.6)


def test_a_snapshot_of_each_kind_of_event_found(tmp_path):
    from pipelines.figures import event_snapshots

    phis = _history()
    truth, _ = _truth(phis)
    lineage = _read(phis, truth)
    found, _ = lineage.events()
    frames = [render_frame(phi) for phi in phis]
    rows = np.stack([truth["frame"], truth["droplet_id"], truth["x"], truth["y"], truth["w"], truth["h"]], 1)
    assert event_snapshots(frames, rows, found, tmp_path / "events.png")
    assert (tmp_path / "events.png").stat().st_size > 5000
    births = [e for e in found if e.kind == "birth"]
    assert not event_snapshots(frames, rows, births, tmp_path / "none.png") and not (tmp_path / "none.png").exists()

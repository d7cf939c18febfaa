"""Labelling flicker (lbm.flicker): break-ups and merges undone within two frames are settled; real ones stay."""

import numpy as np
from conftest import disk_phi

from lbm.droplets import label_droplets
from lbm.flicker import settle_flicker
from lbm.identity import EVENT_DTYPE, IdentityTracker

R, W = 10.0, 2.0
SHAPE = (60, 120)


def _label(separations, centre=60.0, drift=0.0):
    """Truth and events of two disks of radius R whose centres are ``separations[k]`` apart in frame k.

    At a separation under 2R - 2.2 their cores (phi > 0.5) join: one droplet; above, two.
    """
    tracker, truth, events = IdentityTracker(), [], []
    for k, d in enumerate(separations):
        c = centre + drift * k
        labels, table = label_droplets(disk_phi(SHAPE, [(c - d / 2, 30), (c + d / 2, 30)], R, W))
        events.append(tracker.update(k, labels, table))
        truth.append(table)
    return np.concatenate(truth), np.concatenate([e for e in events] + [np.zeros(0, EVENT_DTYPE)])


def _kinds(events):
    return sorted(e.decode() for e in events["kind"] if e != b"birth")


JOINED, APART_BY_A_NECK, APART = 2 * R - 4, 2 * R - 1, 2 * R + 8


def test_a_core_split_for_one_frame_is_one_droplet_throughout():
    truth, events = _label([JOINED, APART_BY_A_NECK, JOINED, JOINED], drift=1.0)
    assert _kinds(events) == ["breakup", "merge"]  # what the frame-by-frame labels say
    settled, ev, counts = settle_flicker(truth, events)
    assert _kinds(ev) == [] and counts["breakups_remerged"] == 1 and counts["breakups"] == counts["merges"] == 0
    assert len(np.unique(settled["droplet_id"])) == 1 and np.array_equal(np.sort(settled["frame"]), np.arange(4))
    raw1, row1 = truth[truth["frame"] == 1], settled[settled["frame"] == 1][0]
    assert row1["area"] == raw1["area"].sum()
    assert row1["x"] == raw1["x"].min() and row1["x"] + row1["w"] == (raw1["x"] + raw1["w"]).max()
    np.testing.assert_allclose(row1["cx"], np.average(raw1["cx"], weights=raw1["area"]), rtol=1e-6)


def test_a_real_breakup_and_a_real_merge_stay():
    truth, events = _label([JOINED, APART_BY_A_NECK, 2 * R + 2, APART, APART, APART])
    settled, ev, counts = settle_flicker(truth, events)
    assert _kinds(ev) == ["breakup"] and counts["breakups_remerged"] == 0
    np.testing.assert_array_equal(settled, truth)
    # children apart for three frames, then joined for good: a break-up and a merge, both real
    truth, events = _label([JOINED, APART, APART, APART, JOINED, JOINED])
    _, ev, counts = settle_flicker(truth, events)
    assert _kinds(ev) == ["breakup", "merge"] and counts["breakups_remerged"] == 0


def test_two_droplets_joined_for_one_frame_keep_their_ids():
    truth, events = _label([APART, APART_BY_A_NECK + 2, JOINED, APART_BY_A_NECK, APART, APART], drift=1.5)
    assert _kinds(events) == ["breakup", "merge"]
    before = truth[truth["frame"] == 0]
    settled, ev, counts = settle_flicker(truth, events)
    assert _kinds(ev) == [] and counts["merges_resplit"] == 1
    after = settled[settled["frame"] == 5]
    for i in before["droplet_id"]:  # each droplet keeps its id, on its own side
        x0 = before["cx"][before["droplet_id"] == i][0]
        x5 = after["cx"][after["droplet_id"] == i][0]
        assert abs(x5 - x0 - 7.5) < 2.0
    assert set(np.unique(settled["droplet_id"])) == set(before["droplet_id"]) | {
        truth[truth["frame"] == 2]["droplet_id"][0]
    }


def test_a_rearrangement_is_left_alone():
    """Two droplets exchanging a part (a child listed by two break-ups) re-merging: not a flicker of one droplet."""
    from lbm.droplets import TRUTH_DTYPE

    rows = [(0, 1, 10), (0, 2, 40), (1, 3, 8), (1, 4, 25), (1, 5, 42), (2, 6, 15), (2, 5, 43)]
    truth = np.zeros(len(rows), TRUTH_DTYPE)
    for r, (f, i, x) in zip(truth, rows):
        r["frame"], r["droplet_id"], r["cx"], r["cy"], r["x"], r["w"], r["h"], r["area"] = f, i, x, 5, x - 4, 8, 8, 50
    truth["parent_id"] = -1
    events = np.array([(1, b"breakup", 1, b"3,4"), (1, b"breakup", 2, b"4,5"), (2, b"merge", 6, b"3,4")], EVENT_DTYPE)
    settled, ev, counts = settle_flicker(truth, events)
    assert counts["breakups_remerged"] == counts["merges_resplit"] == 0
    np.testing.assert_array_equal(ev, events)
    np.testing.assert_array_equal(settled, truth)

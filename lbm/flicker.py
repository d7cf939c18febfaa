"""Labelling flicker: break-ups and merges that the labels undo within a frame or two.

The frame-by-frame labelling (lbm.droplets: cores phi > 0.5) of a squeezed
droplet can split its core in two for a frame or two where a neck thins
below the threshold, and the core bridge of two pressed droplets can join
them for as long: the identity tracker (lbm.identity) then records a
break-up and a merge (or a merge and a break-up) and gives the droplets new
ids, so the ground truth switches identities where the flow did not.
:func:`settle_flicker` undoes those pairs, offline, on the stored table:

* a break-up of P into children S re-merged (S exactly) within ``max_frames``
  frames into C: the children's rows of each frame become one row of P
  (union box, summed area, area-weighted centroid, aspect of the union box),
  and C is P from then on;
* a merge of S into C split again within ``max_frames`` frames into as many
  children: the children take the ids of S (each the nearest to where its
  droplet was last seen, moved on at its last velocity); C keeps its id for
  the frames the two were joined.

A break-up whose children live apart longer, or split in another way, is a
real one and stays, as do real merges. Frames files keep the raw labels;
readers settle them (pipelines.ground_truth) and report how many events went.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

MAX_FLICKER_FRAMES = 2


def _ids(text: bytes) -> list[int]:
    return [int(v) for v in text.decode().split(",") if v]


class _Table:
    """The truth table and events being settled, with renames applied to both."""

    def __init__(self, truth, events):
        self.truth = np.array(truth, copy=True)
        self.events = [list(e) for e in np.asarray(events).tolist()]

    def frames_of(self, i):
        return self.truth["frame"][self.truth["droplet_id"] == i]

    def rename(self, old, new):
        t = self.truth
        t["droplet_id"][t["droplet_id"] == old] = new
        t["parent_id"][t["parent_id"] == old] = new
        for e in self.events:
            if e[2] == old:
                e[2] = new
            if e[3]:
                e[3] = b",".join(str(new if v == old else v).encode() for v in _ids(e[3]))

    def parent_of(self, i):
        """The parent id droplet i was born with (-1: none)."""
        t = self.truth
        rows = t[t["droplet_id"] == i]
        return int(rows["parent_id"][np.argmin(rows["frame"])]) if len(rows) else -1

    def combine(self, ids, into):
        """Each frame's rows of ``ids`` as one row of droplet ``into``."""
        t = self.truth
        sel = np.isin(t["droplet_id"], ids)
        rows, keep, parent = [], ~sel, self.parent_of(into)
        for f in np.unique(t["frame"][sel]):
            part = t[sel & (t["frame"] == f)]
            r = part[0].copy()
            x0, y0 = part["x"].min(), part["y"].min()
            x1, y1 = (part["x"] + part["w"]).max(), (part["y"] + part["h"]).max()
            a = part["area"].astype(float)
            r["x"], r["y"], r["w"], r["h"] = x0, y0, x1 - x0, y1 - y0
            r["area"] = a.sum()
            r["cx"], r["cy"] = (a * part["cx"]).sum() / a.sum(), (a * part["cy"]).sum() / a.sum()
            r["diameter"] = 2 * np.sqrt(a.sum() / np.pi)
            r["aspect"] = max(r["w"], r["h"]) / max(min(r["w"], r["h"]), 1e-6)
            r["cut"] = part["cut"].any()
            r["droplet_id"], r["parent_id"] = into, parent
            rows.append(r)
        out = np.concatenate([t[keep], np.array(rows, t.dtype)])
        self.truth = out[np.lexsort((out["droplet_id"], out["frame"]))]

    def last_seen(self, i, before):
        """(position, velocity) of droplet i at its last frame before ``before``."""
        t = self.truth
        rows = t[(t["droplet_id"] == i) & (t["frame"] < before)]
        rows = rows[np.argsort(rows["frame"])]
        p = np.array([rows["cx"][-1], rows["cy"][-1]], float)
        if len(rows) < 2:
            return p, np.zeros(2)
        q = np.array([rows["cx"][-2], rows["cy"][-2]], float)
        return p, (p - q) / max(rows["frame"][-1] - rows["frame"][-2], 1)

    def first_seen(self, i):
        t = self.truth
        rows = t[t["droplet_id"] == i]
        r = rows[np.argmin(rows["frame"])]
        return int(r["frame"]), np.array([r["cx"], r["cy"]], float)


def _mentions(events, i, frame=None) -> int:
    """How many events (of ``frame``, or of any frame) name droplet ``i``."""
    return sum((frame is None or e[0] == frame) and (e[2] == i or i in _ids(e[3])) for e in events)


def _find(events, kind, frame_from, frame_to, ids):
    """The first event of ``kind`` in [frame_from, frame_to] whose id set (other_ids for merges) is ``ids``."""
    for k, (f, knd, i, other) in enumerate(events):
        if knd != kind or not frame_from <= f <= frame_to:
            continue
        if (set(_ids(other)) if kind == b"merge" else {i}) == ids:
            return k
    return None


def settle_flicker(truth, events, max_frames: int = MAX_FLICKER_FRAMES):
    """(truth, events, counts) with flickering break-up/merge pairs undone (see the module docstring).

    counts: ``breakups_remerged`` and ``merges_resplit`` (pairs undone; each removes two events),
    ``raw_breakups``, ``raw_merges``, ``breakups``, ``merges`` (before and after).
    """
    tab = _Table(truth, events)
    remerged = resplit = 0
    k = 0
    while k < len(tab.events):
        f, kind, i, other = tab.events[k]
        children = set(_ids(other))
        if kind == b"breakup" and children:
            # every child lives only until the merge, which joins exactly them
            m = _find(tab.events, b"merge", f + 1, f + max_frames, children)
            # ... and nothing else happens to them (a child shared by two break-ups is a rearrangement)
            if (
                m is not None
                and all(_mentions(tab.events, c) == 2 for c in children)
                and all(tab.frames_of(c).max() < tab.events[m][0] for c in children)
            ):
                merged = tab.events[m][2]
                tab.combine(sorted(children), i)
                tab.truth["parent_id"][tab.truth["droplet_id"] == merged] = tab.parent_of(i)
                tab.rename(merged, i)
                del tab.events[m], tab.events[k]
                remerged += 1
                continue
        if kind == b"merge" and len(children) > 1:
            b = _find(tab.events, b"breakup", f + 1, f + max_frames, {i})
            # the droplets of the merge take part in nothing else then, nor do the children of the split
            if (
                b is not None
                and len(_ids(tab.events[b][3])) == len(children)
                and _mentions(tab.events, i) == 2
                and all(_mentions(tab.events, p, f) == 1 for p in children)
                and all(_mentions(tab.events, c, tab.events[b][0]) == 1 for c in _ids(tab.events[b][3]))
            ):
                kids, parents = _ids(tab.events[b][3]), sorted(children)
                cost = np.zeros((len(kids), len(parents)))
                for a, c in enumerate(kids):
                    fc, pc = tab.first_seen(c)
                    for j, p in enumerate(parents):
                        pos, vel = tab.last_seen(p, f)
                        last = tab.frames_of(p)
                        gap = fc - last[last < f].max()
                        cost[a, j] = np.hypot(*(pc - pos - vel * gap))
                rows, cols = linear_sum_assignment(cost)
                del tab.events[b], tab.events[k]
                for a, j in zip(rows, cols):
                    tab.truth["parent_id"][tab.truth["droplet_id"] == kids[a]] = tab.parent_of(parents[j])
                    tab.rename(kids[a], parents[j])
                resplit += 1
                continue
        k += 1
    ev = np.array([tuple(e) for e in tab.events], np.asarray(events).dtype)

    def count(e, kind):
        return int((np.asarray(e)["kind"] == kind).sum()) if len(e) else 0

    counts = {
        "breakups_remerged": remerged,
        "merges_resplit": resplit,
        "raw_breakups": count(events, b"breakup"),
        "raw_merges": count(events, b"merge"),
        "breakups": count(ev, b"breakup"),
        "merges": count(ev, b"merge"),
    }
    return tab.truth, ev, counts

"""Break-ups and merges read from the droplets' regions in consecutive frames, then named by the tracks.

The tracks alone hold few of an emulsion's events (vision.track.lineage): a
satellite is below the detector's reach for its first frames, a droplet
pinching off is boxed badly, and the tracker often keeps the parent's id on
one child. The frames themselves hold them: consecutive frames are close
enough in time that a droplet overlaps its own previous footprint, so the
measured droplets' regions (vision.track.centroid.MeasuredDroplets) link
frame to frame by their overlap:

* one region -> one region: the same droplet;
* one region -> several: a break-up; several -> one: a merge;
* a region with no footprint in the frame before: a birth (entering, or made).

A link needs at least MIN_OVERLAP px covering at least MIN_SHARE of one of
the two regions (in a dense packing a droplet that moved also grazes its
neighbours' old footprints by a sliver). A neck that thins for a frame or
two below the labelling threshold splits a region that joins again, and a
film that vanishes for as long joins two that part again: a break-up
re-merged (a merge split again into as many) within FLICKER_FRAMES frames is
no event, the rule the solver's truth is settled by. Regions are then named
by the tracks whose rows are their droplets (IoU >= 1/2 with the region's
box, else the row whose centroid lies on it; the rows of
pipelines.tracking_stage), in the frame nearest the event within
SIDE_FRAMES on its side. A droplet of a break-up or a merge that no track
follows at all can be made a track of its own from its regions
(:meth:`RegionLineage.track_untracked`); an event some droplet of which is
still unnamed is left out (``unnamed``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .lineage import Event

#: px of overlap a link between two frames' regions needs at least
MIN_OVERLAP = 3
#: ... and the share of the smaller side's region it covers
MIN_SHARE = 0.3
#: frames within which a split joined again (a join split again) is labelling flicker, not an event
FLICKER_FRAMES = 2
#: frames of a region's chain looked at on each side of an event for the track that follows it
SIDE_FRAMES = 3
#: the confidence column of the rows of a droplet that only the regions follow (track_untracked)
REGION_CONFIDENCE = 0.5


@dataclasses.dataclass
class _Chain:
    """One droplet's run of regions between events: from frame ``first``, the track (or -1), centroid and
    box (px) of each."""

    first: int
    tracks: list = dataclasses.field(default_factory=list)
    centres: list = dataclasses.field(default_factory=list)
    boxes: list = dataclasses.field(default_factory=list)

    @property
    def last(self) -> int:
        return self.first + len(self.tracks) - 1

    def track(self, frames, tracks=None) -> int | None:
        """The track on this chain's region in the first of ``frames`` that has one (nearest the event
        first; only ids in ``tracks`` where given), None if none."""
        ids = (self.tracks[f - self.first] for f in frames if self.first <= f <= self.last)
        return next((i for i in ids if i >= 0 and (tracks is None or i in tracks)), None)


def tracks_on(labels: np.ndarray, matched: np.ndarray, ids, centroids) -> np.ndarray:
    """(n,) the track on each of a frame's ``n = len(matched)`` measured droplets, -1 where none.

    ``matched`` (n,): the row whose box is the droplet's (MeasuredDroplets.match, -1 none; a row index);
    ``ids``, ``centroids`` (rows, 2) px: the frame's rows' track ids and centroids. A droplet no box
    matches takes the row whose centroid lies on it: a satellite the detector boxes smaller than its
    region is still its track's.
    """
    ids, centroids = np.asarray(ids, int), np.asarray(centroids, float).reshape(-1, 2)
    on = np.full(len(matched), -1)
    on[matched >= 0] = ids[matched[matched >= 0]]
    free = np.setdiff1d(np.arange(len(ids)), matched[matched >= 0])
    h, w = labels.shape
    for r in free:
        x, y = np.rint(centroids[r]).astype(int)
        if 0 <= x < w and 0 <= y < h and labels[y, x] > 0 and on[labels[y, x] - 1] < 0:
            on[labels[y, x] - 1] = ids[r]
    return on


class RegionLineage:
    """Links each frame's droplet regions to the previous frame's; collects chains and raw events.

    Feed frames in order with :meth:`add`; read :meth:`events`.
    """

    def __init__(self):
        self.chains: list[_Chain] = []
        self.raw: list[tuple] = []  # (frame, kind, parent chains, child chains)
        self._labels = None
        self._chain_of = np.zeros(1, np.int64)  # previous frame's label -> chain, index 0 unused
        self._frame = -1

    def add_frame(self, frame: int, droplets, ids, boxes, centroids) -> None:
        """One frame from its droplets (vision.track.centroid.MeasuredDroplets) and the track rows on it:
        track ``ids`` (n,), ``boxes`` (n, 4) px, ``centroids`` (n, 2) px."""
        j = droplets.match(boxes)
        matched = np.full(len(droplets.areas), -1)
        matched[j[j >= 0]] = np.flatnonzero(j >= 0)
        labels = droplets.all_labels()
        self.add(frame, labels, tracks_on(labels, matched, ids, centroids), droplets.centroids, droplets.boxes)

    def add(self, frame: int, labels: np.ndarray, tracks, centroids, boxes=None) -> None:
        """One frame: ``labels`` (H, W) droplet k at k + 1 (0 none); ``tracks`` (n,) the track id on each (-1);
        ``centroids`` (n, 2) px; ``boxes`` (n, 4) px (x, y, w, h), for :meth:`track_untracked`."""
        labels = np.asarray(labels)
        tracks = np.asarray(tracks, int)
        centroids = np.asarray(centroids, float).reshape(-1, 2)
        boxes = np.full((len(tracks), 4), np.nan) if boxes is None else np.asarray(boxes, float).reshape(-1, 4)
        n = len(tracks)
        chain_of = np.zeros(n + 1, np.int64)
        linked = self._labels is not None and frame == self._frame + 1 and self._labels.shape == labels.shape
        if not linked:
            links = np.zeros((1, n + 1), bool)
        else:
            links = self._links(self._labels, labels, len(self._chain_of) - 1, n)
        n_children, n_parents, parent = links.sum(axis=1), links.sum(axis=0), links.argmax(axis=0)
        same = (n_parents == 1) & (n_children[parent] == 1)  # one to one: the same droplet goes on
        for c, t, centre, box in zip(range(1, n + 1), tracks.tolist(), centroids.tolist(), boxes.tolist()):
            if same[c]:
                chain_of[c] = self._chain_of[parent[c]]
            else:
                chain_of[c] = len(self.chains)
                self.chains.append(_Chain(frame))
            chain = self.chains[chain_of[c]]
            chain.tracks.append(t)
            chain.centres.append(tuple(centre))
            chain.boxes.append(tuple(box))
            if n_parents[c] == 0 and linked:  # no footprint in the frame before: entering, or made at a nozzle
                self.raw.append((frame, "birth", (), (int(chain_of[c]),)))
            if n_parents[c] > 1:
                ps = np.flatnonzero(links[:, c])
                self.raw.append((frame, "merge", tuple(int(self._chain_of[p]) for p in ps), (int(chain_of[c]),)))
        for p in np.flatnonzero(n_children > 1):
            kids = np.flatnonzero(links[p])
            self.raw.append((frame, "breakup", (int(self._chain_of[p]),), tuple(int(chain_of[k]) for k in kids)))
        self._labels, self._chain_of, self._frame = labels, chain_of, frame

    @staticmethod
    def _links(prev: np.ndarray, cur: np.ndarray, n_prev: int, n_cur: int) -> np.ndarray:
        """(n_prev + 1, n_cur + 1) bool: which regions of the two frames are linked (row and column 0 unused)."""
        # one count over the pixels of a droplet in either frame: row 0 and column 0 hold each droplet's pixels
        # over the other frame's background, so the row and column sums are the droplets' areas
        either = np.flatnonzero((prev.ravel() != 0) | (cur.ravel() != 0))
        pair = prev.ravel()[either].astype(np.int64) * (n_cur + 1) + cur.ravel()[either]
        counts = np.bincount(pair, minlength=(n_prev + 1) * (n_cur + 1)).reshape(n_prev + 1, n_cur + 1)
        area_prev = counts.sum(axis=1, keepdims=True)
        area_cur = counts.sum(axis=0, keepdims=True)
        share = counts / np.maximum(np.minimum(area_prev, area_cur), 1)
        links = (counts >= MIN_OVERLAP) & (share >= MIN_SHARE)
        links[0, :] = links[:, 0] = False
        return links

    def settled(self) -> list[tuple]:
        """The raw events without the flicker pairs (module docstring)."""
        events = sorted(self.raw)
        mentions: dict = {}
        for e in events:
            for c in {*e[2], *e[3]}:
                mentions[c] = mentions.get(c, 0) + 1
        drop = set()
        for k, (f, kind, parents, children) in enumerate(events):
            if k in drop:
                continue
            for j in range(k + 1, len(events)):
                g, other, ps, cs = events[j]
                if g > f + FLICKER_FRAMES:
                    break
                if j in drop or other == kind:
                    continue
                if kind == "breakup" and set(ps) == set(children) and all(mentions[c] == 2 for c in children):
                    drop.update((k, j))  # the children joined again: the neck flickered
                    break
                if kind == "merge" and ps == children and len(cs) == len(parents) and mentions[children[0]] == 2:
                    drop.update((k, j))  # split again into as many: the film flickered
                    break
        return [e for k, e in enumerate(events) if k not in drop]

    def track_untracked(self, tracks, next_id: int) -> list[tuple]:
        """Track rows for the droplets of the settled break-ups and merges that no track follows at all (a
        satellite that lives a frame or two is never a confirmed track): each such region chain becomes a
        track of its own, ids from ``next_id`` on, so that the event can be written. ``tracks``: the ids
        of the tracks written. Returns the rows (frame, id, x, y, w, h, REGION_CONFIDENCE, cx, cy).
        """
        involved = sorted({c for _, kind, ps, cs in self.settled() if kind != "birth" for c in (*ps, *cs)})
        rows = []
        for c in involved:
            chain = self.chains[c]
            if chain.track(range(chain.first, chain.last + 1), tracks) is not None or np.isnan(chain.boxes).any():
                continue
            chain.tracks = [next_id] * len(chain.tracks)
            for k, (box, centre) in enumerate(zip(chain.boxes, chain.centres)):
                rows.append((chain.first + k, next_id, *box, REGION_CONFIDENCE, *centre))
            next_id += 1
        return rows

    def events(self, tracks=None) -> tuple[list[Event], int]:
        """(the settled events in track ids, sorted by frame; how many were left out, unnamed by the tracks).

        ``tracks``: the ids of the tracks written, where the regions were named as tracking went on (a
        tentative track that never confirmed names nothing); None: every id named.
        """
        out, unnamed = [], 0
        for f, kind, parents, children in self.settled():
            before, after = range(f - 1, f - SIDE_FRAMES - 1, -1), range(f, f + SIDE_FRAMES)
            p_ids = [self.chains[c].track(before, tracks) for c in parents]
            c_ids = [self.chains[c].track(after, tracks) for c in children]
            if None in p_ids or None in c_ids or len(set(p_ids)) < len(p_ids) or len(set(c_ids)) < len(c_ids):
                unnamed += 1
                continue
            # where: the parent just before a break-up, the child at a merge or a birth
            x, y = self.chains[parents[0]].centres[-1] if kind == "breakup" else self.chains[children[0]].centres[0]
            out.append(Event(f, kind, tuple(sorted(p_ids)), tuple(sorted(c_ids)), float(x), float(y)))
        return sorted(out, key=lambda e: (e.frame, e.kind, e.parents)), unnamed

"""Droplet identities across frames, by overlap with the previous frame.

Frames are close enough in time that a droplet overlaps its own previous
footprint. With overlap counts between the previous and current labels:

* one previous <-> one current: the same droplet keeps its id;
* one previous -> several currents: a break-up; the children get new ids and
  ``parent_id`` = the previous id;
* several previous -> one current: a merge; the result gets a new id;
* a current without overlap: a birth (a droplet entering or produced);
* a previous without overlap: an exit.

An overlap counts as a link only if it has at least ``min_overlap`` nodes
and covers at least ``min_share`` of the previous or of the current droplet:
in a dense emulsion a droplet that moved by more than the film thickness
also overlaps its neighbours' old footprints, by a sliver.
"""

from __future__ import annotations

import numpy as np

EVENT_DTYPE = np.dtype([("frame", "i4"), ("kind", "S8"), ("droplet_id", "i4"), ("other_ids", "S64")])


class IdentityTracker:
    """Assigns persistent droplet ids frame by frame.

    Attributes
    ----------
    next_id : int
        The id the next new droplet gets (ids start at 1).
    """

    def __init__(self, min_overlap: int = 3, min_share: float = 0.3):
        self.min_overlap = int(min_overlap)
        self.min_share = float(min_share)
        self.next_id = 1
        self._prev_labels: np.ndarray | None = None
        self._prev_ids = np.zeros(1, np.int64)  # label -> id, index 0 unused

    def _new(self):
        i = self.next_id
        self.next_id += 1
        return i

    def update(self, frame: int, labels: np.ndarray, table: np.ndarray):
        """Fill ``table['droplet_id']``, ``table['parent_id']``, ``table['frame']``; return events."""
        n_cur = len(table)
        events = []
        ids = np.full(n_cur, -1, np.int64)
        parents = np.full(n_cur, -1, np.int64)
        if self._prev_labels is None:
            for k in range(n_cur):
                ids[k] = self._new()
                events.append((frame, b"birth", ids[k], b""))
        else:
            n_prev = len(self._prev_ids) - 1
            both = (self._prev_labels > 0) & (labels > 0)
            pair = self._prev_labels[both].astype(np.int64) * (n_cur + 1) + labels[both]
            counts = np.bincount(pair, minlength=(n_prev + 1) * (n_cur + 1)).reshape(n_prev + 1, n_cur + 1)
            area_prev = (
                counts.sum(axis=1, keepdims=True)
                + np.bincount(self._prev_labels[~both].ravel(), minlength=n_prev + 1)[:, None]
            )
            area_cur = (
                counts.sum(axis=0, keepdims=True) + np.bincount(labels[~both].ravel(), minlength=n_cur + 1)[None, :]
            )
            # a lineage link needs a substantial share of one of the two droplets:
            # in a dense packing a droplet also grazes its neighbours' old footprints
            share = np.maximum(counts / np.maximum(area_prev, 1), counts / np.maximum(area_cur, 1))
            links = (counts >= self.min_overlap) & (share >= self.min_share)
            links[0, :] = links[:, 0] = False
            n_children = links.sum(axis=1)  # per previous droplet
            for c in range(1, n_cur + 1):
                ps = np.flatnonzero(links[:, c])
                if len(ps) == 0:
                    ids[c - 1] = self._new()
                    events.append((frame, b"birth", ids[c - 1], b""))
                elif len(ps) == 1 and n_children[ps[0]] == 1:
                    ids[c - 1] = self._prev_ids[ps[0]]
                elif len(ps) == 1:
                    ids[c - 1] = self._new()
                    parents[c - 1] = self._prev_ids[ps[0]]
                else:
                    ids[c - 1] = self._new()
                    merged = b",".join(str(int(self._prev_ids[p])).encode() for p in ps)
                    events.append((frame, b"merge", ids[c - 1], merged))
            for p in range(1, n_prev + 1):
                if n_children[p] == 0:
                    events.append((frame, b"exit", self._prev_ids[p], b""))
                elif n_children[p] > 1:
                    kids = np.flatnonzero(links[p, 1:])
                    children = b",".join(str(int(ids[k])).encode() for k in kids)
                    events.append((frame, b"breakup", self._prev_ids[p], children))
        table["frame"] = frame
        table["droplet_id"] = ids
        table["parent_id"] = parents
        self._prev_labels = labels
        self._prev_ids = np.concatenate([[0], ids])
        return np.array(events, EVENT_DTYPE)

    def state(self) -> dict:
        """Everything needed to resume (for checkpoints)."""
        return {"next_id": self.next_id, "labels": self._prev_labels, "ids": self._prev_ids}

    def restore(self, state: dict) -> None:
        self.next_id = int(state["next_id"])
        self._prev_labels = state["labels"]
        self._prev_ids = np.asarray(state["ids"], np.int64)

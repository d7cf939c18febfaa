"""Births, break-ups and merges found (pipelines.lineage_stage) scored against the solver's exact events.

A found event matches a true one of the same kind within MAX_FRAMES frames
and one droplet diameter (the parent's for a break-up, the child's for a
merge or a birth), with the right droplets on each side: the true droplets
its tracks follow (the frame-by-frame IoU matches of
pipelines.physics_metrics) nearest the event, the parents' in the frames
before it and the children's from it on, are the true event's parents and
children. Matching is one to one, nearest in time first. Only births after
frame 0 count (the droplets there from the start: no track can see them
begin). The truth is the settled one (lbm.flicker): labelling flicker
undone there is not an event to find.
"""

from __future__ import annotations

import numpy as np

#: frames between a found event and the true one it matches
MAX_FRAMES = 2
#: frames of a track looked at on each side of an event to name the true droplet it follows
SIDE_FRAMES = 3
KINDS = ("breakup", "merge", "birth")


def _followed(matches: np.ndarray) -> dict:
    """{(frame, track id): true droplet id} from match rows (frame, droplet_id, track_id, ...)."""
    return {(int(f), int(t)): int(d) for f, d, t in matches[:, :3]}


def _droplet_of(followed: dict, track: int, frames) -> int | None:
    """The true droplet a track follows in the first of ``frames`` it is matched in (list them nearest the
    event first: in a cascade of events a frame apart the droplets' ids change every frame), None if none."""
    return next((followed[(f, track)] for f in frames if (f, track) in followed), None)


def true_events(events: np.ndarray, truth: np.ndarray) -> list[dict]:
    """The solver's events to find (births after frame 0, break-ups, merges) with where and how large."""
    out = []
    for e in events:
        kind = e["kind"].decode() if isinstance(e["kind"], bytes) else str(e["kind"])
        if kind not in KINDS:
            continue
        f, own = int(e["frame"]), int(e["droplet_id"])
        others = tuple(sorted(int(i) for i in e["other_ids"].decode().split(",") if i))
        if kind == "birth" and f == 0:
            continue  # the droplets there from the start: no track can see them begin
        parents, children = ((own,), others) if kind == "breakup" else (others, (own,))
        # where and how large: the parent just before a break-up, the child just after a merge or a birth
        ref, ref_frame = (own, f - 1) if kind == "breakup" else (own, f)
        row = truth[(truth["droplet_id"] == ref) & (truth["frame"] == ref_frame)]
        x, y, d = (float(row["cx"][0]), float(row["cy"][0]), float(row["diameter"][0])) if len(row) else (0, 0, 0)
        out.append({"frame": f, "kind": kind, "parents": parents, "children": children, "x": x, "y": y, "d": d})
    return out


def event_scores(found, events: np.ndarray, truth: np.ndarray, matches: np.ndarray) -> dict:
    """Per kind: true, found, matched, precision, recall, F1 (None where undefined)."""
    followed = _followed(matches)
    true = true_events(events, truth)
    out = {}
    for kind in KINDS:
        t_k = [t for t in true if t["kind"] == kind]
        f_k = [e for e in found if e.kind == kind]
        taken, hits = set(), 0
        for e in f_k:
            before = range(e.frame - 1, e.frame - SIDE_FRAMES - 1, -1)
            after = range(e.frame, e.frame + SIDE_FRAMES)
            parents = tuple(sorted({_droplet_of(followed, p, before) for p in e.parents} - {None}))
            children = tuple(sorted({_droplet_of(followed, c, after) for c in e.children} - {None}))
            best = None
            for k, t in enumerate(t_k):
                if k in taken or abs(t["frame"] - e.frame) > MAX_FRAMES:
                    continue
                if np.hypot(t["x"] - e.x, t["y"] - e.y) > max(t["d"], 1.0):
                    continue
                if parents != t["parents"] or children != t["children"]:
                    continue
                if best is None or abs(t["frame"] - e.frame) < abs(t_k[best]["frame"] - e.frame):
                    best = k
            if best is not None:
                taken.add(best)
                hits += 1
        p = hits / len(f_k) if f_k else None
        r = hits / len(t_k) if t_k else None
        f1 = 2 * hits / (len(f_k) + len(t_k)) if f_k or t_k else None
        out[kind] = {"true": len(t_k), "found": len(f_k), "matched": hits, "precision": p, "recall": r, "F1": f1}
    return out

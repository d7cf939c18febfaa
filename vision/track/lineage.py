"""Break-ups and merges found from the tracks alone: which tracks a droplet's split or coalescence links.

For camera frames, whose grey levels are no phase fraction; frames in the solver's look are read region
by region instead (vision.track.region_lineage), which finds far more of the events.

A break-up is seen in the tracks in one of two ways: the parent's track ends
and two or more tracks begin where it was (``ended``), or the tracker keeps
the parent's id on one child while another track begins beside it
(``continued``: the parent's area drops by the new track's). A merge is the
same read backwards in time. Each needs what the images show and nothing
else: the droplets' areas conserved within AREA_TOLERANCE (2D: the dispersed
phase's area is its mass), the children within REACH parent diameters of the
parent's centre, extrapolated to their first frame, and all of it within
MAX_GAP frames; where the tracker kept one id through the event, the
droplets' centre of mass on each side agrees (CENTRE_REACH). Positions are
px, areas px^2: measured in the frames where given (``areas``), else
pi w h / 4 of the boxes.

Rows are ``(frame, track_id, x, y, w, h, ...)`` (pipelines.tracking_stage)
with the centroid in columns 7-8 when present (the box centre otherwise).
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: the children's (parents') summed area within this share of the parent's (child's): mass is conserved
AREA_TOLERANCE = 0.3
#: a child begins within this many parent diameters of the parent's extrapolated centre
REACH = 1.0
#: where the tracker kept one droplet's id through the event: the droplets' centre of mass on one side within
#: this many diameters of the other side's (extrapolated) centre
CENTRE_REACH = 0.25
#: frames between the parent's last frame and a child's first (the detector may miss the frame of the split)
MAX_GAP = 2
#: a track continued through a break-up loses at least this share of its area
MIN_DROP = 0.25
#: frames of a track averaged for its area and velocity before (after) an event
WINDOW = 3
#: rows a droplet must be tracked for on its side of an event (unless the video ends or begins first):
#: a fragment the detector boxes for a frame or two, or two droplets boxed as one for a while, is no event
MIN_LIFE = 5


@dataclasses.dataclass(frozen=True)
class Event:
    """One break-up or merge: ``parents`` -> ``children`` (track ids), at ``frame`` (the children's first)."""

    frame: int
    kind: str  # "breakup" or "merge"
    parents: tuple
    children: tuple
    x: float
    y: float


@dataclasses.dataclass
class _Track:
    id: int
    frames: np.ndarray
    x: np.ndarray
    y: np.ndarray
    area: np.ndarray

    @property
    def first(self) -> int:
        return int(self.frames[0])

    @property
    def last(self) -> int:
        return int(self.frames[-1])

    def at(self, f: int) -> int:
        """Index of the row at or nearest after frame f."""
        return int(min(np.searchsorted(self.frames, f), len(self.frames) - 1))

    def area_before(self, f: int) -> float:
        k = np.searchsorted(self.frames, f)
        return float(np.median(self.area[max(0, k - WINDOW) : k])) if k > 0 else np.nan

    def area_from(self, f: int) -> float:
        k = np.searchsorted(self.frames, f)
        return float(np.median(self.area[k : k + WINDOW])) if k < len(self.frames) else np.nan

    def lives_after(self, f: int, n_frames: int) -> bool:
        """Tracked for MIN_LIFE rows from frame f on, or until the video's end."""
        rows = len(self.frames) - np.searchsorted(self.frames, f)
        return bool(rows >= MIN_LIFE or (self.last >= n_frames - 1 and rows >= 1))

    def lives_before(self, f: int) -> bool:
        """Tracked for MIN_LIFE rows before frame f, or since the video's start."""
        rows = int(np.searchsorted(self.frames, f))
        return bool(rows >= MIN_LIFE or (self.first == 0 and rows >= 1))

    def steady_before(self, f: int) -> bool:
        """Its area just before f is its area over the MIN_LIFE rows before (not two droplets boxed as one)."""
        k = int(np.searchsorted(self.frames, f))
        longer = np.median(self.area[max(0, k - MIN_LIFE - WINDOW) : k]) if k else np.nan
        return _conserved(longer, [self.area_before(f)])

    def steady_after(self, f: int) -> bool:
        k = int(np.searchsorted(self.frames, f))
        longer = np.median(self.area[k : k + MIN_LIFE + WINDOW]) if k < len(self.frames) else np.nan
        return _conserved(longer, [self.area_from(f)])

    def position_before(self, f: int) -> np.ndarray:
        """Centre at frame f extrapolated from the rows before f only (where the droplet was going)."""
        k = int(np.searchsorted(self.frames, f))
        return (
            _Track(self.id, self.frames[:k], self.x[:k], self.y[:k], self.area[:k]).position_at(f)
            if k
            else self.position_at(f)
        )

    def position_from(self, f: int) -> np.ndarray:
        """Centre at frame f extrapolated back from the rows from f on only (where the droplet came from)."""
        k = int(np.searchsorted(self.frames, f))
        rest = _Track(self.id, self.frames[k:], self.x[k:], self.y[k:], self.area[k:])
        return rest.position_at(f) if k < len(self.frames) else self.position_at(f)

    def position_at(self, f: int) -> np.ndarray:
        """Centre at frame f: measured when the track has it, else extrapolated from its last or first rows."""
        k = np.searchsorted(self.frames, f)
        if k < len(self.frames) and self.frames[k] == f:
            return np.array([self.x[k], self.y[k]])
        end = k >= len(self.frames)
        sl = slice(-WINDOW, None) if end else slice(0, WINDOW)
        fr, xs, ys = self.frames[sl], self.x[sl], self.y[sl]
        ref = -1 if end else 0
        v = np.zeros(2)
        if len(fr) > 1 and fr[-1] > fr[0]:
            v = np.array([xs[-1] - xs[0], ys[-1] - ys[0]]) / (fr[-1] - fr[0])
        return np.array([xs[ref], ys[ref]]) + v * (f - fr[ref])


def _tracks(rows: np.ndarray, areas=None) -> dict:
    rows = np.asarray(rows, float)
    if not rows.size:  # nothing tracked (a video without a droplet the tracker kept)
        return {}
    order = np.lexsort((rows[:, 0], rows[:, 1]))
    rows = rows[order]
    cx = rows[:, 7] if rows.shape[1] > 8 else rows[:, 2] + rows[:, 4] / 2
    cy = rows[:, 8] if rows.shape[1] > 8 else rows[:, 3] + rows[:, 5] / 2
    area = np.pi * rows[:, 4] * rows[:, 5] / 4 if areas is None else np.asarray(areas, float)[order]
    out = {}
    for tid in np.unique(rows[:, 1]):
        s = rows[:, 1] == tid
        out[int(tid)] = _Track(int(tid), rows[s, 0].astype(int), cx[s], cy[s], area[s])
    return out


def _centre_of_mass(parts: list) -> np.ndarray:
    """The area-weighted centre of (area, position) pairs."""
    areas = np.array([a for a, _ in parts], float)
    return (areas[:, None] * np.array([x for _, x in parts], float)).sum(0) / max(areas.sum(), 1e-12)


def _conserved(whole: float, parts: list) -> bool:
    return bool(np.isfinite(whole) and whole > 0 and abs(sum(parts) - whole) <= AREA_TOLERANCE * whole)


def find_events(rows, n_frames: int | None = None, areas=None) -> list[Event]:
    """Break-ups and merges in track rows (module docstring); sorted by frame.

    ``areas``: each row's droplet area in px^2 measured in its frame (pipelines.size_distribution);
    default pi w h / 4 of the boxes, which a droplet stretched across the diagonal overstates.
    """
    rows = np.asarray(rows, float)
    if not rows.size:
        return []
    tracks = _tracks(rows, areas)
    n_frames = int(rows[:, 0].max()) + 1 if n_frames is None else n_frames
    starts: dict = {}
    ends: dict = {}
    for t in tracks.values():
        starts.setdefault(t.first, []).append(t)
        ends.setdefault(t.last, []).append(t)
    events, used_starts, used_ends = [], set(), set()
    # break-ups, the parent's track ended: children begin within MAX_GAP frames where it was
    for p in sorted(tracks.values(), key=lambda t: t.last):
        if p.last >= n_frames - 1 or p.first == p.last:
            continue
        diameter = 2 * np.sqrt(p.area_before(p.last + 1) / np.pi)
        kids = []
        for f in range(p.last, p.last + MAX_GAP + 1):
            for c in starts.get(f, []):
                if c.id != p.id and c.id not in used_starts and f > p.first:
                    if np.hypot(*(c.position_at(f) - p.position_at(f))) <= REACH * diameter:
                        kids.append(c)
        kids = [c for c in kids if c.lives_after(c.first, n_frames)]
        if len(kids) >= 2 and p.lives_before(p.last + 1) and p.steady_before(p.last + 1):
            first = min(c.first for c in kids)
            kids = [c for c in kids if c.first <= first + MAX_GAP]
            if len(kids) >= 2 and _conserved(p.area_before(p.last + 1), [c.area_from(c.first) for c in kids]):
                x, y = p.position_at(p.last)
                events.append(Event(first, "breakup", (p.id,), tuple(sorted(c.id for c in kids)), x, y))
                used_starts.update(c.id for c in kids)
                used_ends.add(p.id)
    # merges, the child's track new: two or more tracks ended within MAX_GAP frames before it, where it is
    for c in sorted(tracks.values(), key=lambda t: t.first):
        if c.first == 0 or c.id in used_starts:
            continue
        diameter = 2 * np.sqrt(c.area_from(c.first) / np.pi)
        parents = []
        for f in range(c.first - MAX_GAP - 1, c.first + 1):
            for p in ends.get(f, []):
                if p.id != c.id and p.id not in used_ends and p.first < c.first:
                    if np.hypot(*(p.position_at(c.first) - c.position_at(c.first))) <= REACH * diameter:
                        parents.append(p)
        parents = [p for p in parents if p.lives_before(p.last + 1)]
        steady = c.lives_after(c.first, n_frames) and c.steady_after(c.first)
        if (
            len(parents) >= 2
            and steady
            and _conserved(c.area_from(c.first), [p.area_before(p.last + 1) for p in parents])
        ):
            x, y = c.position_at(c.first)
            events.append(Event(c.first, "merge", tuple(sorted(p.id for p in parents)), (c.id,), x, y))
            used_ends.update(p.id for p in parents)
            used_starts.add(c.id)
    # the tracker kept one droplet's id through the event: a new (ended) track beside a continued one
    for t in sorted(tracks.values(), key=lambda t: t.first):
        if t.first == 0 or t.id in used_starts:
            continue
        for p in tracks.values():  # break-up: t begins beside p, and p loses t's area
            if p.id == t.id or not (p.first < t.first <= p.last - 1) or p.id in used_ends:
                continue
            before, after = p.area_before(t.first), p.area_from(t.first)
            d = 2 * np.sqrt(before / np.pi) if before > 0 else 0.0
            # the children's centre of mass is where the parent's was going (momentum is conserved); the
            # new child may start further from it than a diameter, the neck having pulled it off the end
            f = t.first
            centre = _centre_of_mass([(after, p.position_from(f)), (t.area_from(f), t.position_at(f))])
            near = np.hypot(*(centre - p.position_before(f))) <= CENTRE_REACH * d
            lived = p.lives_before(t.first) and p.lives_after(t.first, n_frames) and t.lives_after(t.first, n_frames)
            steady = lived and p.steady_before(t.first) and p.steady_after(t.first)
            if (
                near
                and steady
                and after <= (1 - MIN_DROP) * before
                and _conserved(before, [after, t.area_from(t.first)])
            ):
                x, y = p.position_at(t.first - 1)
                events.append(Event(t.first, "breakup", (p.id,), tuple(sorted((p.id, t.id))), x, y))
                used_starts.add(t.id)
                break
    for t in sorted(tracks.values(), key=lambda t: t.last):
        if t.last >= n_frames - 1 or t.id in used_ends:
            continue
        for c in tracks.values():  # merge: t ends beside c, and c gains t's area
            if c.id == t.id or not (c.first <= t.last < c.last) or c.id in used_starts:
                continue
            before, after = c.area_before(t.last + 1), c.area_from(t.last + 1)
            d = 2 * np.sqrt(after / np.pi) if after > 0 else 0.0
            f = t.last + 1
            centre = _centre_of_mass([(before, c.position_before(f)), (t.area_before(f), t.position_at(f))])
            near = np.hypot(*(centre - c.position_from(f))) <= CENTRE_REACH * d
            gained = after >= (1 + MIN_DROP) * before if before > 0 else False
            lived = c.lives_before(f) and c.lives_after(f, n_frames) and t.lives_before(f)
            steady = lived and c.steady_before(f) and c.steady_after(f)
            if near and gained and steady and _conserved(after, [before, t.area_before(t.last + 1)]):
                x, y = c.position_at(t.last + 1)
                events.append(Event(t.last + 1, "merge", tuple(sorted((c.id, t.id))), (c.id,), x, y))
                used_ends.add(t.id)
                break
    return sorted(events, key=lambda e: (e.frame, e.kind, e.parents))


def find_births(rows, events: list[Event]) -> list[Event]:
    """The tracks that begin after the first frame as no event's child: droplets entering or being made
    (at a nozzle), as ``birth`` events with no parent."""
    children = {(c, e.frame) for e in events for c in e.children}
    out = []
    for t in _tracks(np.asarray(rows, float)).values():
        if t.first > 0 and not any((t.id, f) in children for f in range(t.first - MAX_GAP, t.first + MAX_GAP + 1)):
            out.append(Event(t.first, "birth", (), (t.id,), float(t.x[0]), float(t.y[0])))
    return sorted(out, key=lambda e: (e.frame, e.children))


def lineage_segments(rows, events: list[Event]) -> list[tuple]:
    """The Cell Tracking Challenge's lineage: (segment id, first frame, last frame, parent segment id or 0).

    A track that goes on through an event it took part in (the tracker kept its id) is cut there: the
    part before is the parent, the part after a new segment, so that every segment has one parent at most
    (a merge's child lists its first parent, as the format allows one).
    """
    tracks = _tracks(np.asarray(rows, float))
    cuts: dict = {}
    for e in events:
        for tid in set(e.parents) & set(e.children):
            cuts.setdefault(tid, set()).add(e.frame)
    segments, segment_of, next_id = [], {}, max(tracks, default=0) + 1
    for tid, t in sorted(tracks.items()):
        bounds = [t.first] + sorted(f for f in cuts.get(tid, ()) if t.first < f <= t.last) + [t.last + 1]
        for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
            sid = tid if k == 0 else next_id
            next_id += k > 0
            segments.append([sid, a, b - 1, 0])
            segment_of[(tid, a)] = sid

    def segment(tid, frame, before):
        """The segment of track ``tid`` that ends before ``frame`` (before=True) or starts at or after it."""
        own = sorted((a, s) for (t, a), s in segment_of.items() if t == tid)
        if before:
            prior = [s for a, s in own if a < frame]
            return prior[-1] if prior else own[0][1]
        later = [s for a, s in own if a >= frame]
        return later[0] if later else own[-1][1]

    parent_of = {}
    for e in (e for e in events if e.parents):  # a birth has no parent
        parent = segment(e.parents[0], e.frame, before=True)
        for child in e.children:
            parent_of[segment(child, e.frame, before=False)] = parent
    return [(sid, a, b, parent_of.get(sid, 0)) for sid, a, b, _ in segments]


def write_events(path, events: list[Event]) -> None:
    """events.csv: frame, kind, parents and children (track ids joined by spaces), x, y (px)."""
    with open(path, "w") as f:
        f.write("frame,kind,parents,children,x,y\n")
        for e in events:
            f.write(
                f"{e.frame},{e.kind},{' '.join(map(str, e.parents))},{' '.join(map(str, e.children))},"
                f"{e.x:.2f},{e.y:.2f}\n"
            )


def write_res_track(path, segments: list[tuple]) -> None:
    """res_track.txt of the Cell Tracking Challenge: ``L B E P`` a line (label, begin, end, parent; 0 none)."""
    with open(path, "w") as f:
        for sid, a, b, parent in segments:
            f.write(f"{int(sid)} {int(a)} {int(b)} {int(parent)}\n")

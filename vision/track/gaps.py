"""A track's short gaps bridged: the frames where the detector missed an object the track goes on following.

DeepSORT keeps a track through frames without a detection (its Kalman
state coasts, for up to ``max_age`` frames) and matches it again when the
object is detected again, but it writes rows only for the frames with a
detection. On camera frames a detector drops an object now and then (a
particle's contrast dips under the threshold for a frame, a bubble's rim
touches a neighbour's), so a trajectory read off the rows has holes
where the object was there all along. Offline, each hole of at most
MAX_GAP frames between two rows of one track is filled by the box and
centroid interpolated linearly between them (the standard offline
post-processing of multi-object trackers; an object moves little in a
frame or two), with confidence GAP_CONFIDENCE so that a reader can tell
them from detections.
"""

from __future__ import annotations

import numpy as np

#: the longest run of frames without a detection that is bridged
MAX_GAP = 2
#: the confidence column of a bridged row (no detection there)
GAP_CONFIDENCE = 0.0


def bridged(rows, max_gap: int = MAX_GAP) -> list[tuple]:
    """``rows`` (frame, track_id, x, y, w, h, confidence, cx, cy) with each track's gaps of at most ``max_gap``
    frames filled (module docstring), sorted by frame and id."""
    rows = [tuple(r) for r in rows]
    if not rows or max_gap < 1:
        return rows
    a = np.array(rows, float)
    a = a[np.lexsort((a[:, 0], a[:, 1]))]  # each track's rows in frame order, one track after another
    gaps = (a[1:, 0] - a[:-1, 0]).astype(int) - 1
    added = []
    for j in np.flatnonzero((a[1:, 1] == a[:-1, 1]) & (gaps >= 1) & (gaps <= max_gap)):
        before, after, gap = a[j], a[j + 1], gaps[j]
        for k in range(1, gap + 1):
            row = before + k / (gap + 1) * (after - before)
            added.append(
                (int(before[0]) + k, int(before[1]), *map(float, row[2:6]), GAP_CONFIDENCE, *map(float, row[7:9]))
            )
    out = rows + added
    out.sort(key=lambda r: (r[0], r[1]))
    return out

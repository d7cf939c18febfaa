"""Track states and the read-only view of one track that the tracker hands out."""

from __future__ import annotations

import dataclasses
import enum

import numpy as np


class TrackState(enum.IntEnum):
    """Life cycle: Tentative until n_init consecutive hits, then Confirmed; Deleted when lost."""

    TENTATIVE = 1
    CONFIRMED = 2
    DELETED = 3


@dataclasses.dataclass(frozen=True)
class Track:
    """One track at the current frame.

    Attributes
    ----------
    track_id : int
        Persistent identity (from 1).
    box : ndarray (4,)
        (x, y, w, h) in px, top-left corner, from the filtered state.
    state : TrackState
    age : int
        Frames since the track was created.
    hits : int
        Number of detections associated so far.
    time_since_update : int
        Frames since the last associated detection (0 = updated this frame).
    velocity : ndarray (2,)
        Filtered centre velocity (px/frame).
    detection : int
        Index of the detection associated in the last update (-1 if none).
    """

    track_id: int
    box: np.ndarray
    state: TrackState
    age: int
    hits: int
    time_since_update: int
    velocity: np.ndarray
    detection: int = -1

    def is_confirmed(self) -> bool:
        return self.state == TrackState.CONFIRMED

    def is_tentative(self) -> bool:
        return self.state == TrackState.TENTATIVE

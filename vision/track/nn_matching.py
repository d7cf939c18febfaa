"""Nearest-neighbour cosine metric over each track's recent appearance features (DeepSORT)."""

from __future__ import annotations

import numpy as np


class NearestNeighborDistanceMetric:
    """Keeps the last ``budget`` L2-normalised features per track id (a ring buffer each).

    The distance between a track and a detection is the smallest cosine
    distance 1 - f_track . f_det over the track's stored features.
    """

    def __init__(self, matching_threshold: float = 0.2, budget: int = 100):
        self.matching_threshold = matching_threshold
        self.budget = int(budget)
        self._bank: dict[int, np.ndarray] = {}  # id -> (budget, d) float32
        self._count: dict[int, int] = {}  # id -> features written so far

    def partial_fit(self, features: np.ndarray, ids, active_ids) -> None:
        """Append features (K, d) of tracks ``ids`` (K,), keep only ``active_ids``."""
        for f, i in zip(np.asarray(features, np.float32), ids):
            i = int(i)
            if i not in self._bank:
                self._bank[i] = np.zeros((self.budget, len(f)), np.float32)
                self._count[i] = 0
            self._bank[i][self._count[i] % self.budget] = f
            self._count[i] += 1
        active = set(int(i) for i in active_ids)
        for i in [k for k in self._bank if k not in active]:
            del self._bank[i], self._count[i]

    def distance(self, features: np.ndarray, ids, candidates: np.ndarray | None = None) -> np.ndarray:
        """Cost (len(ids), len(features)): min cosine distance; 1 where a track has no samples.

        ``candidates`` (len(ids), len(features)) bool, optional: only these
        pairs are computed (the others stay 1), e.g. the pairs inside the
        Kalman gate, which for droplets are a few per track.
        """
        ids = [int(i) for i in ids]
        feats = np.asarray(features, np.float32)
        out = np.ones((len(ids), len(feats)))
        for k, i in enumerate(ids):
            bank = self._bank.get(i)
            if bank is None:
                continue
            cols = np.arange(len(feats)) if candidates is None else np.flatnonzero(candidates[k])
            if len(cols) == 0:
                continue
            n = min(self._count[i], self.budget)
            out[k, cols] = 1.0 - (bank[:n] @ feats[cols].T).max(axis=0)
        return out

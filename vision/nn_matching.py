"""Nearest-neighbour cosine metric over each track's recent appearance features (DeepSORT)."""
from __future__ import annotations

import numpy as np


class NearestNeighborDistanceMetric:
    """Keeps the last ``budget`` L2-normalised features per track id.

    The distance between a track and a detection is the smallest cosine
    distance 1 - f_track . f_det over the track's stored features.
    """

    def __init__(self, matching_threshold: float = 0.2, budget: int | None = 100):
        self.matching_threshold = matching_threshold
        self.budget = budget
        self.samples: dict[int, np.ndarray] = {}

    def partial_fit(self, features: np.ndarray, ids: np.ndarray, active_ids) -> None:
        """Append features (K, d) of tracks ``ids`` (K,), keep only ``active_ids``."""
        for f, i in zip(features, ids):
            s = self.samples.get(int(i))
            s = f[None] if s is None else np.vstack([s, f[None]])
            if self.budget is not None and len(s) > self.budget:
                s = s[-self.budget:]
            self.samples[int(i)] = s
        active = set(int(i) for i in active_ids)
        self.samples = {k: v for k, v in self.samples.items() if k in active}

    def distance(self, features: np.ndarray, ids) -> np.ndarray:
        """Cost (len(ids), len(features)): min cosine distance; 1 for tracks without samples."""
        ids = [int(i) for i in ids]
        out = np.ones((len(ids), len(features)))
        have = [k for k, i in enumerate(ids) if i in self.samples]
        if not have or len(features) == 0:
            return out
        stacks = [self.samples[ids[k]] for k in have]
        lengths = np.array([len(s) for s in stacks])
        sims = np.vstack(stacks) @ np.asarray(features).T  # (sum samples, M): one matmul for all tracks
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        out[have] = 1.0 - np.maximum.reduceat(sims, starts, axis=0)
        return out

"""Assignment stages of DeepSORT: min-cost matching, gating, and the matching cascade."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

INFTY_COST = 1e5


def min_cost_matching(cost: np.ndarray, max_distance: float, rows=None, cols=None):
    """Hungarian assignment on ``cost[rows][:, cols]``, dropping pairs costlier than max_distance.

    Returns (matches as (row, col) index pairs, unmatched rows, unmatched cols),
    in the indices of the full matrix.
    """
    rows = np.arange(cost.shape[0]) if rows is None else np.asarray(rows, int)
    cols = np.arange(cost.shape[1]) if cols is None else np.asarray(cols, int)
    if len(rows) == 0 or len(cols) == 0:
        return np.zeros((0, 2), int), rows, cols
    sub = cost[np.ix_(rows, cols)].copy()
    sub[sub > max_distance] = max_distance + 1e-5
    r, c = linear_sum_assignment(sub)
    ok = sub[r, c] <= max_distance
    matches = np.stack([rows[r[ok]], cols[c[ok]]], axis=1)
    unmatched_rows = np.setdiff1d(rows, matches[:, 0])
    unmatched_cols = np.setdiff1d(cols, matches[:, 1])
    return matches, unmatched_rows, unmatched_cols


def gate_cost_matrix(cost: np.ndarray, gating_distance: np.ndarray, threshold: float) -> np.ndarray:
    """Set the cost of pairs whose squared Mahalanobis distance exceeds ``threshold`` to infinity."""
    cost = cost.copy()
    cost[gating_distance > threshold] = INFTY_COST
    return cost


def matching_cascade(
    cost: np.ndarray, max_distance: float, time_since_update: np.ndarray, depth: int, rows=None, cols=None
):
    """DeepSORT's cascade: tracks seen 1 frame ago choose first, then 2 frames ago, ...

    ``cost`` (tracks x detections) is computed once; each level assigns the
    still-free detections to the tracks with ``time_since_update == level``.
    """
    rows = np.arange(cost.shape[0]) if rows is None else np.asarray(rows, int)
    free = np.arange(cost.shape[1]) if cols is None else np.asarray(cols, int)
    tsu = np.asarray(time_since_update)
    all_matches = []
    for level in range(1, depth + 1):
        if len(free) == 0:
            break
        level_rows = rows[tsu[rows] == level]
        if len(level_rows) == 0:
            continue
        m, _, free = min_cost_matching(cost, max_distance, level_rows, free)
        all_matches.append(m)
    matches = np.concatenate(all_matches) if all_matches else np.zeros((0, 2), int)
    unmatched_rows = np.setdiff1d(rows, matches[:, 0])
    return matches, unmatched_rows, free

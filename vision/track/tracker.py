"""DeepSORT multi-object tracker (Wojke, Bewley & Paulus 2017), vectorised over tracks.

Per frame: ``tracker.predict()`` then ``tracker.update(boxes, scores, features)``
(or ``tracker.step(...)`` for both). Association, as in the reference:

1. matching cascade on confirmed tracks with the appearance cost (min cosine
   distance to the track's last ``nn_budget`` features), gated by the squared
   Mahalanobis distance of the Kalman prediction (chi-square 0.95, 4 dof);
2. IoU matching (1 - IoU <= max_iou_distance) of the tentative tracks and the
   tracks missed for one frame against the detections left over.

``max_centre_distance`` (default None: DeepSORT as published) adds a third,
droplet-aware stage: tentative tracks seen in the last frame that are still
unmatched take the nearest detection left over whose centre is within that
many track sizes (sqrt(w h)) of the predicted centre and whose area is within
2x. A droplet that moves more than its size per frame never overlaps its
previous box, so without it its track is never confirmed.

``frame_shape`` (default None: as published) makes the IoU stage edge-aware
too: a droplet cut by the frame's border grows or shrinks in its box as it
enters or leaves, which the constant-velocity box model does not follow (the
centre moves at half the far edge's speed while the aspect ratio's velocity
barely changes), so a track seen in the last frame whose box touched the
border is also compared, by IoU, with that last box against detections
touching the border; the better of the two costs counts.

Without features (``features=None``, no embedder) it runs motion only: step 1
is skipped and all tracks enter the IoU stage against their predicted boxes,
a SORT-like tracker for ablations.
"""

from __future__ import annotations

import numpy as np

from ..conventions import xyah_to_xywh, xywh_to_xyah
from .iou_matching import centre_cost, edge_touching, iou_cost
from .kalman_filter import CHI2INV95, KalmanFilter
from .linear_assignment import gate_cost_matrix, matching_cascade, min_cost_matching
from .nn_matching import NearestNeighborDistanceMetric
from .track_state import Track, TrackState


class Tracker:
    """DeepSORT tracker.

    Parameters
    ----------
    max_cosine_distance : float
        Appearance gate of the cascade (cosine distance).
    nn_budget : int
        Features kept per track.
    max_iou_distance : float
        Largest 1 - IoU accepted in the IoU stage.
    max_age : int
        Frames a confirmed track survives without detections.
    n_init : int
        Consecutive hits that confirm a tentative track.
    gating_threshold : float
        Squared Mahalanobis gate (default chi2inv95 with 4 dof = 9.4877).
    max_centre_distance : float or None
        Gate of the droplet-aware third stage, in track sizes (None: no such stage).
    frame_shape : (H, W) or None
        The frames' size in px, for the edge-aware IoU stage (None: as published).
    """

    def __init__(
        self,
        max_cosine_distance: float = 0.2,
        nn_budget: int = 100,
        max_iou_distance: float = 0.7,
        max_age: int = 30,
        n_init: int = 3,
        gating_threshold: float = CHI2INV95[4],
        kalman: KalmanFilter | None = None,
        max_centre_distance: float | None = None,
        frame_shape: tuple[int, int] | None = None,
    ):
        self.max_iou_distance = max_iou_distance
        self.max_centre_distance = max_centre_distance
        self.frame_shape = frame_shape
        self.max_age = max_age
        self.n_init = n_init
        self.gating_threshold = gating_threshold
        self.kf = kalman or KalmanFilter()
        self.metric = NearestNeighborDistanceMetric(max_cosine_distance, nn_budget)
        self._next_id = 1
        self.mean = np.zeros((0, 8))
        self.cov = np.zeros((0, 8, 8))
        self.ids = np.zeros(0, int)
        self.state = np.zeros(0, int)
        self.hits = np.zeros(0, int)
        self.age = np.zeros(0, int)
        self.tsu = np.zeros(0, int)
        self.det = np.zeros(0, int)  # index of the detection each track got this frame, -1 if none
        self.last = np.zeros((0, 4))  # each track's last associated detection box (x, y, w, h)
        self._features: dict[int, list] = {}  # features not yet handed to the metric, per track id

    # ------------------------------------------------------------------ API
    def predict(self) -> None:
        """Propagate every track one frame ahead (call once per frame, before update)."""
        if len(self.ids):
            self.mean, self.cov = self.kf.predict(self.mean, self.cov)
        self.age += 1
        self.tsu += 1

    def update(self, boxes, scores=None, features=None) -> None:
        """Associate this frame's detections and manage the track life cycle.

        boxes : (M, 4) (x, y, w, h) px; scores : (M,) or None;
        features : (M, d) L2-normalised appearance features, or None (motion only).
        """
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        z = xywh_to_xyah(boxes)
        matches, unmatched_tracks, unmatched_dets = self._match(z, boxes, features)
        self.det = np.full(len(self.ids), -1)
        if len(matches):
            t, d = matches[:, 0], matches[:, 1]
            self.det[t] = d
            self.last[t] = boxes[d]
            self.mean[t], self.cov[t] = self.kf.update(self.mean[t], self.cov[t], z[d])
            self.hits[t] += 1
            self.tsu[t] = 0
            promote = (self.state[t] == TrackState.TENTATIVE) & (self.hits[t] >= self.n_init)
            self.state[t[promote]] = TrackState.CONFIRMED
        if len(unmatched_tracks):
            u = unmatched_tracks
            lost = (self.state[u] == TrackState.TENTATIVE) | (self.tsu[u] > self.max_age)
            self.state[u[lost]] = TrackState.DELETED
        if features is not None:
            features = np.asarray(features, float)
            for t, d in matches:
                self._features.setdefault(int(self.ids[t]), []).append(features[d])
        new_ids = self._initiate(z[unmatched_dets])
        self.last = np.concatenate([self.last, boxes[unmatched_dets]])
        self.det = np.concatenate([self.det, np.asarray(unmatched_dets, int)])
        if features is not None:
            for i, d in zip(new_ids, unmatched_dets):
                self._features[int(i)] = [features[d]]
        alive = self.state != TrackState.DELETED
        for name in ("mean", "cov", "ids", "state", "hits", "age", "tsu", "det", "last"):
            setattr(self, name, getattr(self, name)[alive])
        if features is not None:
            # as the reference: features reach the metric once their track is confirmed
            confirmed = self.ids[self.state == TrackState.CONFIRMED]
            flush = [i for i in confirmed.tolist() if i in self._features]
            feats = [np.asarray(self._features.pop(i)) for i in flush]
            owners = np.concatenate([np.full(len(f), i) for f, i in zip(feats, flush)]) if flush else []
            self.metric.partial_fit(np.concatenate(feats) if flush else np.zeros((0, 1)), owners, confirmed)
            live = set(self.ids.tolist())
            self._features = {k: v for k, v in self._features.items() if k in live}

    def step(self, boxes, scores=None, features=None) -> list[Track]:
        """predict() + update(); return the confirmed tracks updated in this frame."""
        self.predict()
        self.update(boxes, scores, features)
        return [t for t in self.tracks if t.is_confirmed() and t.time_since_update == 0]

    @property
    def tracks(self) -> list[Track]:
        """All live tracks (tentative and confirmed) as read-only views."""
        boxes = xyah_to_xywh(self.mean) if len(self.ids) else np.zeros((0, 4))
        return [
            Track(
                int(i),
                boxes[k],
                TrackState(int(self.state[k])),
                int(self.age[k]),
                int(self.hits[k]),
                int(self.tsu[k]),
                self.mean[k, 4:6].copy(),
                int(self.det[k]),
            )
            for k, i in enumerate(self.ids)
        ]

    # ------------------------------------------------------------- internals
    def _initiate(self, z: np.ndarray) -> np.ndarray:
        """Start tentative tracks from measurements; return their ids."""
        if len(z) == 0:
            return np.zeros(0, int)
        mean, cov = self.kf.initiate(z)
        n = len(z)
        self.mean = np.concatenate([self.mean, mean])
        self.cov = np.concatenate([self.cov, cov])
        self.ids = np.concatenate([self.ids, np.arange(self._next_id, self._next_id + n)])
        self._next_id += n
        self.state = np.concatenate([self.state, np.full(n, int(TrackState.TENTATIVE))])
        self.hits = np.concatenate([self.hits, np.ones(n, int)])
        self.age = np.concatenate([self.age, np.ones(n, int)])
        self.tsu = np.concatenate([self.tsu, np.zeros(n, int)])
        return self.ids[-n:]

    def _match(self, z, boxes, features):
        n_tracks, n_dets = len(self.ids), len(z)
        all_tracks = np.arange(n_tracks)
        if n_tracks == 0 or n_dets == 0:
            return np.zeros((0, 2), int), all_tracks, np.arange(n_dets)
        confirmed = all_tracks[self.state == TrackState.CONFIRMED]
        unconfirmed = all_tracks[self.state != TrackState.CONFIRMED]
        if features is not None and len(confirmed):
            gate = self.kf.gating_distance(self.mean[confirmed], self.cov[confirmed], z)
            inside = gate <= self.gating_threshold
            # appearance distances only inside the gate: the rest is infinite anyway
            cost = self.metric.distance(np.asarray(features), self.ids[confirmed], candidates=inside)
            cost = gate_cost_matrix(cost, gate, self.gating_threshold)
            m, unmatched_c, free = matching_cascade(
                cost, self.metric.matching_threshold, self.tsu[confirmed], self.max_age
            )
            matches_a = np.stack([confirmed[m[:, 0]], m[:, 1]], axis=1) if len(m) else np.zeros((0, 2), int)
            unmatched_c = confirmed[unmatched_c]
            recent = unmatched_c[self.tsu[unmatched_c] == 1]
            iou_tracks = np.concatenate([unconfirmed, recent])
            left_over = np.setdiff1d(unmatched_c, recent)
        else:
            matches_a, free, iou_tracks, left_over = np.zeros((0, 2), int), np.arange(n_dets), all_tracks, []
        predicted = xyah_to_xywh(self.mean[iou_tracks]) if len(iou_tracks) else np.zeros((0, 4))
        cost = iou_cost(predicted, boxes)
        if self.frame_shape is not None and len(iou_tracks):
            # seen in the last frame: a box grows or shrinks from one frame to the next, and a track lost at
            # the border for longer (motion only keeps it in this stage) must not take the next droplet there
            at_edge = edge_touching(self.last[iou_tracks], self.frame_shape) & (self.tsu[iou_tracks] == 1)
            det_at_edge = edge_touching(boxes, self.frame_shape)
            if at_edge.any() and det_at_edge.any():
                rows, cols = np.ix_(at_edge, det_at_edge)
                cost[rows, cols] = np.minimum(
                    cost[rows, cols], iou_cost(self.last[iou_tracks[at_edge]], boxes[det_at_edge])
                )
        m, unmatched_i, free = min_cost_matching(cost, self.max_iou_distance, None, free)
        matches_b = np.stack([iou_tracks[m[:, 0]], m[:, 1]], axis=1) if len(m) else np.zeros((0, 2), int)
        if self.max_centre_distance is not None and len(unmatched_i) and len(free):
            fresh = unmatched_i[(self.state[iou_tracks[unmatched_i]] == TrackState.TENTATIVE)]
            fresh = fresh[self.tsu[iou_tracks[fresh]] == 1]
            cost = centre_cost(predicted, boxes)
            m, _, free = min_cost_matching(cost, self.max_centre_distance, fresh, free)
            unmatched_i = np.setdiff1d(unmatched_i, m[:, 0])
            matches_c = np.stack([iou_tracks[m[:, 0]], m[:, 1]], axis=1) if len(m) else np.zeros((0, 2), int)
            matches_b = np.concatenate([matches_b, matches_c])
        matches = np.concatenate([matches_a, matches_b]).astype(int)
        unmatched = np.concatenate([np.asarray(left_over, int), iou_tracks[unmatched_i]]).astype(int)
        return matches, unmatched, np.asarray(free, int)

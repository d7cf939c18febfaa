"""IoU cost between track boxes and detections, vectorised (boxes are x, y, w, h in px)."""

import numpy as np

from ..conventions import iou_matrix


def iou_cost(track_boxes: np.ndarray, det_boxes: np.ndarray) -> np.ndarray:
    """1 - IoU, the cost DeepSORT's IoU stage minimises."""
    return 1.0 - iou_matrix(track_boxes, det_boxes)


def centre_cost(track_boxes: np.ndarray, det_boxes: np.ndarray, max_area_ratio: float = 2.0) -> np.ndarray:
    """Centre distance in units of the track's size sqrt(w h); infinite where the areas differ more than
    ``max_area_ratio`` times: the cost of the tracker's optional droplet-aware stage (``max_centre_distance``).

    A droplet smaller than its displacement per frame never overlaps its last box, so the IoU stage can
    never confirm its track; its centre is still within a diameter or so of where it was.
    """
    t, d = np.asarray(track_boxes, float).reshape(-1, 4), np.asarray(det_boxes, float).reshape(-1, 4)
    tc, dc = t[:, :2] + t[:, 2:] / 2, d[:, :2] + d[:, 2:] / 2
    size = np.sqrt(np.maximum(t[:, 2] * t[:, 3], 1e-12))
    cost = np.hypot(*(tc[:, None] - dc[None]).transpose(2, 0, 1)) / size[:, None]
    ratio = (d[None, :, 2] * d[None, :, 3]) / np.maximum(t[:, None, 2] * t[:, None, 3], 1e-12)
    cost[(ratio > max_area_ratio) | (ratio < 1 / max_area_ratio)] = np.inf
    return cost


def edge_touching(boxes: np.ndarray, frame_shape, margin: float = 1.0) -> np.ndarray:
    """Whether each box (x, y, w, h) reaches within ``margin`` px of the frame's border (H, W).

    Pixel centres are at integers (vision.conventions): the frame spans -1/2 .. W - 1/2.
    """
    b = np.asarray(boxes, float).reshape(-1, 4)
    h, w = frame_shape
    lo = np.minimum(b[:, 0], b[:, 1]) <= -0.5 + margin
    return lo | (b[:, 0] + b[:, 2] >= w - 0.5 - margin) | (b[:, 1] + b[:, 3] >= h - 0.5 - margin)

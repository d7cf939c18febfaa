"""IoU cost between track boxes and detections, vectorised (boxes are x, y, w, h in px)."""

import numpy as np

from ..conventions import iou_matrix


def iou_cost(track_boxes: np.ndarray, det_boxes: np.ndarray) -> np.ndarray:
    """1 - IoU, the cost DeepSORT's IoU stage minimises."""
    return 1.0 - iou_matrix(track_boxes, det_boxes)

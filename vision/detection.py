"""Box conversions between (x, y, w, h) and the filter's (cx, cy, aspect, h), in px."""
import numpy as np


def xywh_to_xyah(boxes: np.ndarray) -> np.ndarray:
    """(x, y, w, h) top-left boxes -> (cx, cy, w/h, h)."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    return np.stack([b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2, b[:, 2] / np.maximum(b[:, 3], 1e-9), b[:, 3]],
                    axis=1)


def xyah_to_xywh(states: np.ndarray) -> np.ndarray:
    """(cx, cy, w/h, h, ...) -> (x, y, w, h) top-left boxes."""
    s = np.asarray(states, float)
    w = s[:, 2] * s[:, 3]
    return np.stack([s[:, 0] - w / 2, s[:, 1] - s[:, 3] / 2, w, s[:, 3]], axis=1)

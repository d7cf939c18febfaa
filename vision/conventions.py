"""The conventions every part of ``vision`` shares: frames, boxes, IoU, NMS (numpy only).

Frames
    2-D uint8 arrays (H, W) in image order (row = y, origin top-left);
    :func:`as_grey` turns what cameras and files give (colour, 16-bit,
    float in [0, 1]) into that, and :func:`pad_to_multiple` pads to the
    network's stride (right and bottom, edge pixels repeated, never
    rescaled).

Boxes
    ``(x, y, w, h)`` in pixels: top-left corner and size, with *pixel
    centres at integer coordinates*, so a box around columns i..j has
    x = i - 0.5 and w = j - i + 1 (the solver's ground truth, the
    detector's output and the tracker all use it). Two other forms exist,
    each converted here only:

    * YOLO label rows ``(class, cx, cy, w, h)`` normalised by the image
      size, in Darknet's convention where pixel k spans [k, k + 1]:
      :func:`yolo_labels` and :func:`from_yolo_labels`; the network's raw
      boxes are in that convention too (:data:`DARKNET_SHIFT`);
    * the Kalman filter's ``(cx, cy, w/h, h)``: :func:`xywh_to_xyah` and
      :func:`xyah_to_xywh`.

Droplets
    A droplet's phase field phi (+1 inside, -1 outside) crosses its
    interface as -tanh(d / width), d the signed distance from the interface
    (px, positive outside), as the solver's does: :func:`interface_phi`,
    which the synthetic images and crops draw with.

Importing this module imports neither torch nor OpenCV.
"""

from __future__ import annotations

import numpy as np

#: Darknet's pixel k spans [k, k + 1]; ours is centred on k. Subtract from Darknet x, y.
DARKNET_SHIFT = 0.5
#: The network's total stride: input sides must be multiples of it.
STRIDE = 32


# --------------------------------------------------------------------------------------------- frames
#: the sensor depths a 16-bit container holds (bits); a frame's is the smallest that holds its brightest pixel
SENSOR_BITS = (8, 10, 12, 14, 16)
#: the image files a folder of frames is read from (lower-case suffixes)
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


def bit_depth_max(a: np.ndarray) -> int:
    """The largest value of the smallest of SENSOR_BITS that holds ``a``'s maximum (255, 1023, ..., 65535).

    Scientific cameras write 10-, 12- or 14-bit pixels into 16-bit files:
    read as 16 bits, a 12-bit frame would use a sixteenth of the grey scale.
    """
    top = int(a.max()) if a.size else 0
    return next(((1 << b) - 1 for b in SENSOR_BITS if top < (1 << b)), 65535)


def as_grey(image, depth_max: int | None = None) -> np.ndarray:
    """Validate one frame: (H, W) or (H, W, 3|4) uint8 or uint16, or float in [0, 1] -> uint8 (H, W).

    ``depth_max``: the white level of 16-bit frames (the stack's :func:`bit_depth_max`, so that every frame
    of a recording is scaled alike); None: this frame's own.
    """
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        grey = a[..., :3].mean(axis=2)
        a = grey.astype(a.dtype) if a.dtype in (np.uint8, np.uint16) else grey  # integer frames stay integer
    if a.ndim != 2:
        raise ValueError(f"frame of shape {a.shape}: expected (H, W) grey or (H, W, 3) colour")
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.uint16:  # 16-bit containers of 8- to 16-bit cameras: the depth the frames use
        top = bit_depth_max(a) if depth_max is None else depth_max
        return np.round(np.minimum(a, top) * (255.0 / top)).astype(np.uint8)
    if np.issubdtype(a.dtype, np.floating):
        if a.size and (a.min() < 0 or a.max() > 1):
            raise ValueError("float frames must lie in [0, 1]")
        return np.round(a * 255).astype(np.uint8)
    raise ValueError(f"frame dtype {a.dtype} not supported (uint8, uint16, or float in [0, 1])")


def stack_depth(frames) -> int | None:
    """The white level every 16-bit frame of ``frames`` (a sample of a recording) fits: None when none is 16-bit."""
    tops = [bit_depth_max(np.asarray(f)) for f in frames if np.asarray(f).dtype == np.uint16]
    return max(tops) if tops else None


def padded_size(n: int, multiple: int = STRIDE) -> int:
    """The smallest multiple of ``multiple`` that is >= n."""
    return -(-n // multiple) * multiple


def pad_to_multiple(images: np.ndarray, multiple: int = STRIDE) -> np.ndarray:
    """Pad (..., H, W) right/bottom to multiples of ``multiple`` by repeating edge pixels.

    Boxes keep their pixel positions: padding only adds rows and columns
    after the last ones.
    """
    h, w = images.shape[-2:]
    pad = [(0, 0)] * (images.ndim - 2) + [(0, padded_size(h, multiple) - h), (0, padded_size(w, multiple) - w)]
    return np.pad(images, pad, mode="edge")


def interface_phi(distance, width: float) -> np.ndarray:
    """phi = -tanh(d / width) at signed distance d from a droplet's interface (px, > 0 outside)."""
    return -np.tanh(distance / width)


# ---------------------------------------------------------------------------------------------- boxes
def _corners(boxes):
    """(x1, y1, x2, y2, area) columns of (x, y, w, h) boxes."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    return b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3], b[:, 2] * b[:, 3]


def _iou(a, b):
    """IoU of boxes in ``_corners`` form (columns broadcast against each other); 0 where both are empty."""
    iw = np.maximum(np.minimum(a[2], b[2]) - np.maximum(a[0], b[0]), 0.0)
    ih = np.maximum(np.minimum(a[3], b[3]) - np.maximum(a[1], b[1]), 0.0)
    inter = iw * ih
    union = a[4] + b[4] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU (len(a), len(b)) of two sets of (x, y, w, h) boxes; 0 where both are empty."""
    return _iou([c[:, None] for c in _corners(a)], [c[None] for c in _corners(b)])


def matched_pairs(a: np.ndarray, b: np.ndarray, threshold: float = 0.5) -> int:
    """How many boxes of ``a`` and ``b`` (x, y, w, h, ...) pair one to one at IoU >= threshold, best IoU first."""
    if not len(a) or not len(b):
        return 0
    iou = iou_matrix(np.asarray(a, float)[:, :4], np.asarray(b, float)[:, :4])
    n = 0
    while iou.max() >= threshold:
        i, j = np.unravel_index(iou.argmax(), iou.shape)
        n += 1
        iou[i, :], iou[:, j] = 0.0, 0.0
    return n


def nms(dets: np.ndarray, iou_threshold: float = 0.45) -> np.ndarray:
    """Greedy non-maximum suppression of (N, 5) x, y, w, h, score rows; the kept rows, best first."""
    if len(dets) == 0:
        return dets.reshape(0, 5)
    d = dets[np.argsort(-dets[:, 4])]
    corners = _corners(d[:, :4])  # once: the loop compares one kept box with the rest
    alive = np.ones(len(d), bool)
    keep = []
    for i in range(len(d)):
        if not alive[i]:
            continue
        keep.append(i)
        rest = np.flatnonzero(alive[i + 1 :]) + i + 1
        if len(rest) == 0:
            break
        iou = _iou([c[i] for c in corners], [c[rest] for c in corners])
        alive[rest[iou > iou_threshold]] = False
    return d[keep]


def clipped_to_frame(boxes: np.ndarray, shape) -> np.ndarray:
    """(N, >=4) boxes cut to the frame of ``shape`` (H, W), whose pixels span [-0.5, W - 0.5] x [-0.5, H - 0.5]:
    what a frame shows of an object its edge cuts (the network guesses the rest beyond it). Other columns kept."""
    out = np.array(boxes, dtype=np.float32)
    if not out.size:
        return out
    h, w = shape
    x0, y0 = np.maximum(out[:, 0], -0.5), np.maximum(out[:, 1], -0.5)
    x1, y1 = np.minimum(out[:, 0] + out[:, 2], w - 0.5), np.minimum(out[:, 1] + out[:, 3], h - 0.5)
    out[:, 0], out[:, 1] = x0, y0
    out[:, 2], out[:, 3] = np.maximum(x1 - x0, 0.0), np.maximum(y1 - y0, 0.0)
    return out


def yolo_labels(boxes, shape) -> np.ndarray:
    """(x, y, w, h) px boxes -> YOLO rows (class 0, cx, cy, w, h) normalised, clipped to the image.

    Boxes clipped to 2 px or less in either direction are dropped.
    """
    h, w = shape
    b = np.asarray(boxes, float).reshape(-1, 4)
    x0, y0 = np.clip(b[:, 0], -0.5, w - 0.5), np.clip(b[:, 1], -0.5, h - 0.5)
    x1, y1 = np.clip(b[:, 0] + b[:, 2], -0.5, w - 0.5), np.clip(b[:, 1] + b[:, 3], -0.5, h - 0.5)
    keep = (x1 - x0 > 2) & (y1 - y0 > 2)
    cx, cy = (x0 + x1) / 2 + DARKNET_SHIFT, (y0 + y1) / 2 + DARKNET_SHIFT
    return np.stack([np.zeros(keep.sum()), cx[keep] / w, cy[keep] / h, (x1 - x0)[keep] / w, (y1 - y0)[keep] / h], 1)


def from_yolo_labels(cxcywh, shape) -> np.ndarray:
    """Normalised (cx, cy, w, h) in Darknet's convention -> (x, y, w, h) px boxes: the inverse of yolo_labels."""
    h, w = shape
    t = np.asarray(cxcywh, float).reshape(-1, 4) * [w, h, w, h]
    return np.column_stack([t[:, 0] - t[:, 2] / 2 - DARKNET_SHIFT, t[:, 1] - t[:, 3] / 2 - DARKNET_SHIFT, t[:, 2:]])


def xywh_to_xyah(boxes: np.ndarray) -> np.ndarray:
    """(x, y, w, h) top-left boxes -> the Kalman filter's (cx, cy, w/h, h)."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    return np.stack(
        [b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2, b[:, 2] / np.maximum(b[:, 3], 1e-9), b[:, 3]], axis=1
    )


def xyah_to_xywh(states: np.ndarray) -> np.ndarray:
    """(cx, cy, w/h, h, ...) -> (x, y, w, h) top-left boxes."""
    s = np.asarray(states, float)
    w = s[:, 2] * s[:, 3]
    return np.stack([s[:, 0] - w / 2, s[:, 1] - s[:, 3] / 2, w, s[:, 3]], axis=1)

"""Decode YOLO head outputs to boxes, and non-maximum suppression (numpy)."""
from __future__ import annotations

import numpy as np
import torch


def decode(heads, anchors_per_head, net_wh):
    """Raw heads -> per image arrays (N, 5): x, y, w, h (px on the network input), score.

    bx = (i + sigmoid(tx))/W * net_w, bw = exp(tw) * anchor_w; score = sigmoid(obj) * sigmoid(cls).
    """
    net_w, net_h = net_wh
    per_image = None
    for head, anchors in zip(heads, anchors_per_head):
        B, ch, H, W = head.shape
        A = len(anchors)
        p = head.detach().float().view(B, A, ch // A, H, W).permute(0, 1, 3, 4, 2)
        gy, gx = torch.meshgrid(torch.arange(H), torch.arange(W), indexing="ij")
        anc = torch.tensor(anchors, dtype=torch.float32)
        cx = (gx + torch.sigmoid(p[..., 0])) / W * net_w
        cy = (gy + torch.sigmoid(p[..., 1])) / H * net_h
        w = torch.exp(p[..., 2].clamp(max=8)) * anc[None, :, None, None, 0]
        h = torch.exp(p[..., 3].clamp(max=8)) * anc[None, :, None, None, 1]
        score = torch.sigmoid(p[..., 4]) * torch.sigmoid(p[..., 5:]).max(dim=-1).values
        out = torch.stack([cx - w / 2, cy - h / 2, w, h, score], -1).view(B, -1, 5).numpy()
        per_image = out if per_image is None else np.concatenate([per_image, out], axis=1)
    return list(per_image)


def nms(dets: np.ndarray, iou_threshold: float = 0.45) -> np.ndarray:
    """Greedy NMS on (N, 5) x, y, w, h, score; returns the kept rows, best first."""
    if len(dets) == 0:
        return dets.reshape(0, 5)
    order = np.argsort(-dets[:, 4])
    d = dets[order]
    x1, y1 = d[:, 0], d[:, 1]
    x2, y2 = x1 + d[:, 2], y1 + d[:, 3]
    area = d[:, 2] * d[:, 3]
    keep = []
    alive = np.ones(len(d), bool)
    for i in range(len(d)):
        if not alive[i]:
            continue
        keep.append(i)
        rest = np.flatnonzero(alive[i + 1:]) + i + 1
        if len(rest) == 0:
            break
        iw = np.clip(np.minimum(x2[i], x2[rest]) - np.maximum(x1[i], x1[rest]), 0, None)
        ih = np.clip(np.minimum(y2[i], y2[rest]) - np.maximum(y1[i], y1[rest]), 0, None)
        inter = iw * ih
        iou = inter / (area[i] + area[rest] - inter + 1e-12)
        alive[rest[iou > iou_threshold]] = False
    return d[keep]


def postprocess(heads, anchors_per_head, net_wh, conf_threshold=0.25, iou_threshold=0.45):
    """Decoded, thresholded, NMS-ed detections per image: list of (N, 5) arrays."""
    return [nms(d[d[:, 4] >= conf_threshold], iou_threshold) for d in decode(heads, anchors_per_head, net_wh)]

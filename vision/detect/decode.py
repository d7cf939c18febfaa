"""Between frames and the network: frames -> input tensor, raw YOLO heads -> boxes.

Boxes leave :func:`decode` in Darknet's convention (pixel k spans [k, k + 1])
on the network input; the detector shifts them to ours
(``vision.conventions.DARKNET_SHIFT``).
"""

from __future__ import annotations

import numpy as np
import torch

from ..conventions import nms


def to_input(images: np.ndarray) -> torch.Tensor:
    """uint8 (B, H, W) -> float (B, 3, H, W) in [0, 1], grey replicated on three channels."""
    x = torch.from_numpy(np.ascontiguousarray(images)).float().div_(255.0)
    return x[:, None].expand(-1, 3, -1, -1).contiguous()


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


def postprocess(heads, anchors_per_head, net_wh, conf_threshold=0.25, iou_threshold=0.45):
    """Decoded, thresholded, NMS-ed detections per image (Darknet convention): list of (N, 5) arrays."""
    return [nms(d[d[:, 4] >= conf_threshold], iou_threshold) for d in decode(heads, anchors_per_head, net_wh)]

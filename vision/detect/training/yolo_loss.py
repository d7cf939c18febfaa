"""The YOLOv3 loss as Darknet's [yolo] layer computes it.

For each ground-truth box (normalised cx, cy, w, h on the network input):
the best anchor by shape IoU among *all* anchors; if that anchor belongs to
this head, the cell containing the centre is responsible. Its terms, scaled
by 2 - w h: x and y as binary cross-entropy of sigmoid(t) against the
fractional cell offset (the gradient Darknet uses), w and h as 1/2 squared
error in log space, objectness BCE toward 1 and class BCE. Every other
prediction gets objectness BCE toward 0, except those whose decoded box
overlaps some truth with IoU > ignore_thresh (0.7). Summed, divided by the
batch size.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F


def _wh_iou(wh1, wh2):
    inter = torch.min(wh1[:, None], wh2[None]).prod(-1)
    return inter / (wh1.prod(-1)[:, None] + wh2.prod(-1)[None] - inter)


def _box_iou(a, b):
    """IoU of (N, 4) and (M, 4) boxes in (cx, cy, w, h)."""
    a1, a2 = a[:, None, :2] - a[:, None, 2:] / 2, a[:, None, :2] + a[:, None, 2:] / 2
    b1, b2 = b[None, :, :2] - b[None, :, 2:] / 2, b[None, :, :2] + b[None, :, 2:] / 2
    inter = (torch.min(a2, b2) - torch.max(a1, b1)).clamp(min=0).prod(-1)
    return inter / (a[:, None, 2:].prod(-1) + b[None, :, 2:].prod(-1) - inter + 1e-12)


def yolo_loss(heads, targets, anchors_all, masks, net_wh, ignore_thresh=0.7):
    """heads: list of raw outputs (B, A*(5+C), H, W); targets: list per image of (n, 4) normalised cxcywh.

    anchors_all: (6, 2) anchor sizes in px; masks: per head the anchor indices.
    Returns (total loss, dict of parts).
    """
    device = heads[0].device
    anchors_all = torch.as_tensor(anchors_all, dtype=torch.float32, device=device)
    net_w, net_h = net_wh
    anchors_norm = anchors_all / torch.tensor([net_w, net_h], device=device)
    B = heads[0].shape[0]
    parts = {"xy": 0.0, "wh": 0.0, "obj": 0.0, "noobj": 0.0, "cls": 0.0}
    for head, mask in zip(heads, masks):
        A = len(mask)
        _, ch, H, W = head.shape
        C = ch // A - 5
        p = head.view(B, A, 5 + C, H, W).permute(0, 1, 3, 4, 2)  # (B, A, H, W, 5+C)
        gy, gx = torch.meshgrid(torch.arange(H, device=device), torch.arange(W, device=device), indexing="ij")
        anc = anchors_norm[mask]  # (A, 2)
        with torch.no_grad():
            pcx = (gx + torch.sigmoid(p[..., 0])) / W
            pcy = (gy + torch.sigmoid(p[..., 1])) / H
            pw = torch.exp(p[..., 2].clamp(max=8)) * anc[None, :, None, None, 0]
            ph = torch.exp(p[..., 3].clamp(max=8)) * anc[None, :, None, None, 1]
        noobj = torch.ones(B, A, H, W, dtype=torch.bool, device=device)
        obj_t = torch.zeros(B, A, H, W, device=device)
        for b in range(B):
            t = targets[b]
            if len(t) == 0:
                continue
            t = torch.as_tensor(t, dtype=torch.float32, device=device)
            pred = torch.stack([pcx[b], pcy[b], pw[b], ph[b]], -1).view(-1, 4)
            best_iou = _box_iou(pred, t).max(dim=1).values.view(A, H, W)
            noobj[b] &= best_iou <= ignore_thresh
            best = _wh_iou(t[:, 2:], anchors_norm).argmax(dim=1)
            for k, m in enumerate(mask):
                sel = best == m
                if not sel.any():
                    continue
                ts = t[sel]
                i = (ts[:, 0] * W).long().clamp(0, W - 1)
                j = (ts[:, 1] * H).long().clamp(0, H - 1)
                scale = 2 - ts[:, 2] * ts[:, 3]
                pr = p[b, k, j, i]  # (n, 5+C)
                tx, ty = ts[:, 0] * W - i, ts[:, 1] * H - j
                tw = torch.log(ts[:, 2] / anc[k, 0] + 1e-12)
                th = torch.log(ts[:, 3] / anc[k, 1] + 1e-12)
                parts["xy"] = (
                    parts["xy"]
                    + (
                        scale
                        * (
                            F.binary_cross_entropy_with_logits(pr[:, 0], tx, reduction="none")
                            + F.binary_cross_entropy_with_logits(pr[:, 1], ty, reduction="none")
                        )
                    ).sum()
                )
                parts["wh"] = parts["wh"] + (scale * 0.5 * ((pr[:, 2] - tw) ** 2 + (pr[:, 3] - th) ** 2)).sum()
                parts["cls"] = parts["cls"] + F.binary_cross_entropy_with_logits(
                    pr[:, 5:], torch.ones_like(pr[:, 5:]), reduction="sum"
                )
                obj_t[b, k, j, i] = 1.0
        obj_logit = p[..., 4]
        pos = obj_t > 0
        parts["obj"] = parts["obj"] + F.binary_cross_entropy_with_logits(obj_logit[pos], obj_t[pos], reduction="sum")
        neg = noobj & ~pos
        parts["noobj"] = parts["noobj"] + F.binary_cross_entropy_with_logits(
            obj_logit[neg], torch.zeros_like(obj_logit[neg]), reduction="sum"
        )
    total = sum(parts.values()) / B
    return total, {k: float(v.detach() if torch.is_tensor(v) else v) / B for k, v in parts.items()}

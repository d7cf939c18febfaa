"""AP@0.5 as Darknet's ``detector map`` computes it (AlexeyAB, default settings).

Detections of all images are ranked by confidence; each is matched to the
ground-truth box of its image with the highest IoU; it is a true positive
if that IoU >= 0.5 and that truth is not taken yet, else a false positive.
AP is the area under the precision-recall curve made monotone
(precision at recall r = the best precision at any recall >= r), summed at
every recall point.
"""

from __future__ import annotations

import numpy as np

from ..conventions import iou_matrix


def average_precision(detections, truths, iou_threshold=0.5) -> float:
    """detections: per image (N, 5) x, y, w, h, score; truths: per image (M, 4) x, y, w, h (px)."""
    n_truth = sum(len(t) for t in truths)
    if n_truth == 0:
        return float("nan")
    rows = [(d[4], k, d[:4]) for k, dets in enumerate(detections) for d in np.asarray(dets).reshape(-1, 5)]
    rows.sort(key=lambda r: -r[0])
    taken = [np.zeros(len(t), bool) for t in truths]
    tp = np.zeros(len(rows))
    for n, (_, k, box) in enumerate(rows):
        t = np.asarray(truths[k]).reshape(-1, 4)
        if len(t) == 0:
            continue
        ious = iou_matrix(box, t)[0]
        j = int(np.argmax(ious))
        if ious[j] >= iou_threshold and not taken[k][j]:
            taken[k][j] = True
            tp[n] = 1
    ctp = np.cumsum(tp)
    recall = ctp / n_truth
    precision = ctp / np.arange(1, len(rows) + 1)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))

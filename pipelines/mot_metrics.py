"""Tracking scores (HOTA, CLEAR MOT, identity) with TrackEval's metric classes.

TrackEval (PyPI ``trackeval``, a maintained fork of the MOTChallenge code)
computes the metrics; this module only turns our rows into its per-sequence
input: per frame the ground-truth and tracker ids (relabelled 0..n-1) and
their box IoU matrix. HOTA is averaged over IoU thresholds 0.05..0.95 as
TrackEval does; CLEAR (MOTA, MOTP, ID switches, fragmentations, MT/PT/ML)
and IDF1 use IoU >= 0.5.

TrackEval is installed without its dependencies (``pip install --no-deps
trackeval==1.3.0``, as the Makefile does): its metadata asks for
opencv-python, which needs libGL, and the metric classes use only numpy
and scipy.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np

from vision.conventions import iou_matrix


def sequence_data(gt: np.ndarray, tracks: np.ndarray, n_frames: int) -> dict:
    """TrackEval's per-sequence dict from rows (frame, id, x, y, w, h), 0-based frames."""
    gt = np.asarray(gt, float).reshape(-1, 6)
    tracks = np.asarray(tracks, float).reshape(-1, 6)
    gt_map = {v: k for k, v in enumerate(np.unique(gt[:, 1]).tolist())}
    tr_map = {v: k for k, v in enumerate(np.unique(tracks[:, 1]).tolist())}
    data = {
        "num_timesteps": n_frames,
        "num_gt_ids": len(gt_map),
        "num_tracker_ids": len(tr_map),
        "num_gt_dets": len(gt),
        "num_tracker_dets": len(tracks),
        "gt_ids": [],
        "tracker_ids": [],
        "similarity_scores": [],
    }
    for f in range(n_frames):
        g, t = gt[gt[:, 0] == f], tracks[tracks[:, 0] == f]
        data["gt_ids"].append(np.array([gt_map[i] for i in g[:, 1].tolist()], int))
        data["tracker_ids"].append(np.array([tr_map[i] for i in t[:, 1].tolist()], int))
        data["similarity_scores"].append(iou_matrix(g[:, 2:6], t[:, 2:6]))
    return data


def metric_classes():
    """TrackEval's (CLEAR, HOTA, Identity); ValueError with the install line when it is missing."""
    try:
        # its import prints a note for each optional dataset whose dependency is absent
        with contextlib.redirect_stdout(io.StringIO()):
            from trackeval.metrics import CLEAR, HOTA, Identity
    except ImportError:
        raise ValueError("the tracking metrics need TrackEval: pip install --no-deps trackeval==1.3.0") from None
    return CLEAR, HOTA, Identity


def tracking_metrics(gt, tracks, n_frames: int) -> dict:
    """HOTA, DetA, AssA, LocA, MOTA, MOTP, IDF1, IDSW, Frag, MT, PT, ML and counts, as plain floats/ints.

    gt, tracks: rows (frame, id, x, y, w, h) with 0-based frames; boxes in px.
    """
    CLEAR, HOTA, Identity = metric_classes()
    data = sequence_data(gt, tracks, n_frames)
    hota = HOTA().eval_sequence(data)
    clear = CLEAR({"THRESHOLD": 0.5, "PRINT_CONFIG": False}).eval_sequence(data)
    ident = Identity({"THRESHOLD": 0.5, "PRINT_CONFIG": False}).eval_sequence(data)
    out = {k: float(np.mean(hota[k])) for k in ("HOTA", "DetA", "AssA", "LocA")}
    out.update({k: float(clear[k]) for k in ("MOTA", "MOTP", "MODA")})
    out.update({k: int(clear[k]) for k in ("IDSW", "Frag", "MT", "PT", "ML", "CLR_TP", "CLR_FN", "CLR_FP")})
    out.update(
        {
            "IDF1": float(ident["IDF1"]),
            "IDP": float(ident["IDP"]),
            "IDR": float(ident["IDR"]),
            "gt_ids": data["num_gt_ids"],
            "tracker_ids": data["num_tracker_ids"],
            "gt_dets": data["num_gt_dets"],
            "tracker_dets": data["num_tracker_dets"],
        }
    )
    return out

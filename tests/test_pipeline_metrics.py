"""Validation metrics of the pipelines on hand-worked cases."""

import numpy as np
import pytest

from lbm.droplets import TRUTH_DTYPE
from lbm.identity import EVENT_DTYPE
from pipelines.mot_metrics import tracking_metrics
from pipelines.physics_metrics import physics_metrics

# the fields a hand-worked truth row gives, in order; the rest of the solver's truth rows are zero
ROW = ("frame", "droplet_id", "cx", "cy", "x", "y", "w", "h")


def test_one_identity_switch_by_hand():
    # two droplets over 4 frames; the tracker splits the second one into ids 8 (frames 0-1) and 9 (2-3)
    gt = [(f, 1, 10 + f, 10, 10, 10) for f in range(4)] + [(f, 2, 50, 10, 10, 10) for f in range(4)]
    tr = [(f, 7, 10 + f, 10, 10, 10) for f in range(4)] + [(f, 8 if f < 2 else 9, 50, 10, 10, 10) for f in range(4)]
    m = tracking_metrics(gt, tr, 4)
    assert m["IDSW"] == 1 and m["CLR_FN"] == 0 and m["CLR_FP"] == 0
    assert m["MOTA"] == pytest.approx(1 - 1 / 8)
    # IDTP = 4 (1<->7) + 2 (2<->8): IDF1 = 2*6 / (8 + 8)
    assert m["IDF1"] == pytest.approx(12 / 16)
    # DetA = 1; AssA = (4 * 1 + 4 * 2/4) / 8; HOTA = sqrt(DetA * AssA)
    assert m["DetA"] == pytest.approx(1.0) and m["AssA"] == pytest.approx(0.75)
    assert m["HOTA"] == pytest.approx(np.sqrt(0.75))


def test_misses_and_false_positives_by_hand():
    gt = [(f, 1, 10, 10, 10, 10) for f in range(5)]
    tr = [(f, 3, 10, 10, 10, 10) for f in (0, 1, 3, 4)] + [(2, 4, 80, 80, 10, 10)]  # frame 2 missed, one FP
    m = tracking_metrics(gt, tr, 5)
    assert (m["CLR_TP"], m["CLR_FN"], m["CLR_FP"], m["IDSW"]) == (4, 1, 1, 0)
    assert m["MOTA"] == pytest.approx(1 - 2 / 5)
    assert m["Frag"] == 1
    assert m["MT"] == 0 and m["PT"] == 1  # tracked 4 of 5 frames: mostly tracked needs more than 80 %


def _truth(rows, fields=ROW):
    """Solver-layout truth table (lbm.droplets.TRUTH_DTYPE) from rows of ``fields``."""
    table = np.zeros(len(rows), TRUTH_DTYPE)
    for k, name in enumerate(fields):
        table[name] = [r[k] for r in rows]
    return table


def test_centroid_and_velocity_errors_by_hand():
    # one droplet moving 2 px/frame; its exact centroid sits 0.3 px right of the box centre
    truth = _truth([(f, 5, 20.3 + 2 * f, 20.0, 10 + 2 * f, 15, 20, 10) for f in range(4)])
    # the track box is 0.4 px below the truth box in every frame
    tracks = np.array([(f, 1, 10 + 2 * f, 15.4, 20, 10, 0.9) for f in range(4)])
    events = np.zeros(0, EVENT_DTYPE)
    phys, errors = physics_metrics(truth, events, tracks, 4)
    assert phys["matched"] == 4
    assert errors == pytest.approx(np.full(4, np.hypot(0.3, 0.4)))
    assert phys["centroid_rmse_px"] == pytest.approx(0.5)
    assert phys["velocity_rmse_px_per_frame"] == pytest.approx(0.0, abs=1e-5)
    assert phys["mean_speed_px_per_frame"] == pytest.approx(2.0)


def test_breakup_children_with_new_tracks_are_counted():
    # droplet 1 breaks into 2 and 3 at frame 2; the tracker gives 2 a new track and 3 the parent's
    rows = [
        (0, 1, 30, 20, 10, 10, 40, 20),
        (1, 1, 32, 20, 12, 10, 40, 20),
        (2, 2, 24, 20, 4, 15, 20, 10),
        (2, 3, 44, 20, 34, 15, 20, 10),
        (3, 2, 24, 20, 4, 15, 20, 10),
        (3, 3, 46, 20, 36, 15, 20, 10),
    ]
    truth = _truth(rows)
    tracks = np.array(
        [
            (0, 1, 10, 10, 40, 20, 1),
            (1, 1, 12, 10, 40, 20, 1),
            (2, 1, 34, 15, 20, 10, 1),
            (3, 1, 36, 15, 20, 10, 1),
            (2, 6, 4, 15, 20, 10, 1),
            (3, 6, 4, 15, 20, 10, 1),
        ],
        float,
    )
    events = np.array([(2, b"breakup", 1, b"2,3")], EVENT_DTYPE)
    phys, _ = physics_metrics(truth, events, tracks, 4)
    assert phys["breakup"] == {"breakups": 1, "children": 2, "new_track": 1, "parent_track": 1, "unmatched": 0}


def test_recall_by_shape_counts_the_missed_elongated_droplet():
    from pipelines.detection_recall import recall_by_shape

    truth = _truth(
        [
            (0, 1, 15, 15, 10, 10, 10, 10, 80, 1.0),
            (0, 2, 60, 15, 40, 13, 40, 4, 120, 8.0),
            (1, 1, 17, 15, 12, 10, 10, 10, 80, 1.0),
        ],
        (*ROW, "area", "aspect"),
    )
    dets = [np.array([[10.0, 10, 10, 10, 0.9], [50, 10, 12, 12, 0.8]]), np.array([[12.0, 10, 10, 10, 0.9]])]
    r = recall_by_shape(truth, dets)
    assert r["aspect"][0] == {"bin": "1-1.3", "droplets": 2, "recall": 1.0}
    assert r["aspect"][3] == {"bin": ">= 3", "droplets": 1, "recall": 0.0}
    assert r["area"][0]["droplets"] == 3 and r["area"][0]["recall"] == 2 / 3


def test_measured_centroids_replace_box_centres_when_the_rows_have_them():
    truth = _truth([(f, 5, 20.3 + 2 * f, 20.0, 10 + 2 * f, 15, 20, 10) for f in range(4)])
    events = np.zeros(0, EVENT_DTYPE)
    # same boxes as above, but each row carries a measured centroid 0.1 px left of the truth
    tracks = np.array([(f, 1, 10 + 2 * f, 15.4, 20, 10, 0.9, 20.2 + 2 * f, 20.0) for f in range(4)])
    phys, errors = physics_metrics(truth, events, tracks, 4)
    assert errors == pytest.approx(np.full(4, 0.1), abs=1e-5)  # truth is float32
    assert phys["velocity_rmse_px_per_frame"] == pytest.approx(0.0, abs=1e-5)

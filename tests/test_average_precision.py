"""AP@0.5 against hand-worked examples."""

import numpy as np
import pytest

from vision.conventions import nms
from vision.detect.average_precision import average_precision

T = [np.array([[0, 0, 10, 10], [20, 0, 10, 10]], float)]


def test_perfect_detections_give_ap_1():
    d = [np.array([[0, 0, 10, 10, 0.9], [20, 0, 10, 10, 0.8]])]
    assert average_precision(d, T) == pytest.approx(1.0)


def test_hand_worked_ranking():
    # ranked: TP (0.9), FP (0.8), TP (0.7): P/R = (1, .5), (.5, .5), (.667, 1)
    # monotone precision: 1 up to recall .5, .667 from .5 to 1 -> AP = .5 + .5 * 2/3
    d = [np.array([[0, 0, 10, 10, 0.9], [50, 50, 10, 10, 0.8], [20, 0, 10, 10, 0.7]])]
    assert average_precision(d, T) == pytest.approx(0.5 + 0.5 * 2 / 3)


def test_each_truth_matched_once_and_iou_threshold():
    # a duplicate of the first truth is a false positive; a box with IoU 1/3 is too
    d = [np.array([[0, 0, 10, 10, 0.9], [0, 0, 10, 10, 0.8], [25, 0, 10, 10, 0.7]])]
    # ranks: TP, FP, FP -> recall .5 at precision 1, never reaches 1: AP = .5
    assert average_precision(d, T) == pytest.approx(0.5)


def test_missed_truth_caps_recall():
    d = [np.array([[0, 0, 10, 10, 0.9]])]
    assert average_precision(d, T) == pytest.approx(0.5)


def test_nms_keeps_the_best_of_overlapping_boxes():
    d = np.array([[0, 0, 10, 10, 0.6], [1, 0, 10, 10, 0.9], [30, 30, 10, 10, 0.5]])
    k = nms(d, 0.45)
    assert k[:, 4].tolist() == [0.9, 0.5]

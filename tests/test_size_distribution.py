"""The droplet size distribution from the tracks against the solver's phase field."""

import numpy as np
import pytest

from lbm.droplets import label_droplets
from lbm.phase_field import tanh_disks
from lbm.render import render_frame
from pipelines.size_distribution import ks_distance, size_metrics, tracked_areas, uncut


@pytest.mark.parametrize("radius", [6.0, 11.5, 20.0, 33.0])
def test_areas_measured_in_the_frame_are_the_solvers_phi_above_zero_counts(radius):
    # with a large droplet beside them: the frame's grey levels of the two phases are read from its
    # histogram (vision.track.centroid.phase_levels), which needs more than 0.5 % of droplet cores
    discs = [(60.0, 50.0, radius), (150.3, 52.7, radius * 0.8), (240.6, 49.2, radius * 1.1), (380.0, 55.0, 40.0)]
    phi = tanh_disks((110, 440), [d[:2] for d in discs], [d[2] for d in discs], width=2.0)
    _, truth = label_droplets(phi)
    rows = np.column_stack(
        [np.zeros(len(truth)), np.arange(len(truth)), truth["x"], truth["y"], truth["w"], truth["h"]]
    )
    areas = tracked_areas([render_frame(phi)], rows)
    # 8-bit grey levels: nodes within 1/210 of phi = 0 can fall either side of the threshold
    np.testing.assert_allclose(areas, truth["area"], rtol=0.02, atol=2)


def test_a_box_without_a_measured_droplet_keeps_its_ellipse_area():
    rows = np.array([[0, 1, 10.0, 10.0, 20.0, 10.0]])
    assert tracked_areas([np.full((64, 64), 20, np.uint8)], rows)[0] == pytest.approx(np.pi * 20 * 10 / 4)


def test_ks_distance_is_zero_for_the_same_sample_and_one_for_disjoint_ones():
    a = np.random.default_rng(0).normal(100, 5, 400)
    assert ks_distance(a, a.copy()) == 0.0 and ks_distance(a, a + 1000) == 1.0
    assert ks_distance(a, []) is None


def test_droplets_cut_by_the_border_are_left_out_on_both_sides():
    rows = np.array([[0, 1, -0.5, 10, 12, 20], [0, 2, 30, 10, 20, 20], [0, 3, 50, 10, 13.5, 20]], float)
    assert uncut(rows, (64, 64)).tolist() == [False, True, False]
    truth = np.zeros(2, [("area", "f4"), ("cut", "?")])
    truth["area"], truth["cut"] = [400, 90], [False, True]
    m = size_metrics(truth, rows, np.array([90.0, 400.0, 100.0]), (64, 64))
    assert m["ks_distance"] == 0.0 and m["tracked"] == m["true"] == 1


def test_only_frames_the_network_read_in_the_solvers_look_are_measured_by_its_rule():
    from pipelines.size_distribution import reads_phase_fraction

    assert reads_phase_fraction({"detector": "native"}) and reads_phase_fraction({"detector": "native, inverted"})
    assert not reads_phase_fraction({"detector": "segmentation, dark blobs + faint dark blobs"})
    assert not reads_phase_fraction({"detector": "camera"})
    # a camera frame the network reads in the solver's look is still no phase fraction
    from pipelines.sources import ArraySource

    assert not reads_phase_fraction({"detector": "native"}, ArraySource(np.zeros((1, 8, 8), np.uint8)))

"""The dispersed phase's velocity field: the solver's binned sums, the tracks' field, and the two compared."""

import numpy as np

from lbm.dispersed_velocity import binned_sums, grid_shape
from lbm.droplets import label_droplets
from lbm.phase_field import tanh_disks
from pipelines.velocity_field import events_along, exact_field, track_velocities, tracked_field, velocity_metrics


def _flow(shape, velocity):
    """Droplets moving rigidly with ``velocity(cx, cy)`` (px/frame) over 12 frames: the per-frame binned sums of
    their nodes' velocities (lu/ts at 1 step a frame) and their track rows (frame, id, box, conf, centroid)."""
    rng = np.random.default_rng(4)
    ys = np.linspace(18, shape[0] - 18, 7)
    starts = np.column_stack([np.r_[rng.uniform(25, 35, 7), rng.uniform(85, 95, 7)], np.r_[ys, ys]])
    radii = rng.uniform(7, 10, len(starts))
    sums, rows, centres = [], [], starts.copy()
    for frame in range(12):
        phi = tanh_disks(shape, centres, radii)
        labels, table = label_droplets(phi)
        ux, uy = np.zeros(shape), np.zeros(shape)
        for k, row in enumerate(table, start=1):
            ux[labels == k], uy[labels == k] = velocity(row["cx"], row["cy"])
            own = int(np.argmin(np.hypot(*(centres - [row["cx"], row["cy"]]).T)))  # the track's id: which disc
            rows.append([frame, own, row["x"], row["y"], row["w"], row["h"], 1.0, row["cx"], row["cy"]])
        sums.append(binned_sums(labels, table, ux, uy))
        centres = centres + np.array([velocity(x, y) for x, y in centres])  # each moves as its nodes do
    return np.array(sums), np.array(rows, float)


def test_binned_sums_count_every_node_of_uncut_droplets_only():
    phi = tanh_disks((60, 80), [(20, 30), (78, 30)], [8, 8])  # the second is cut by the right edge
    labels, table = label_droplets(phi)
    assert table["cut"].tolist() == [False, True]
    sums = binned_sums(labels, table, np.full((60, 80), 0.02), np.full((60, 80), -0.01), bin_px=25)
    assert sums.shape == (3, *grid_shape((60, 80), 25)) == (3, 3, 4)
    assert sums[0].sum() == (labels == 1).sum()
    np.testing.assert_allclose(sums[1].sum(), 0.02 * (labels == 1).sum(), rtol=1e-6)
    np.testing.assert_allclose(sums[2].sum(), -0.01 * (labels == 1).sum(), rtol=1e-6)


def test_pooled_bins_are_the_coarser_bins():
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 4, (60, 90)).astype(np.int32)
    table = np.zeros(3, [("cut", "?")])
    ux, uy = rng.normal(size=(2, 60, 90))
    fine = exact_field(binned_sums(labels, table, ux, uy, bin_px=10)[None], pool=3)
    coarse = exact_field(binned_sums(labels, table, ux, uy, bin_px=30)[None])
    for key in ("nodes", "ux", "uy"):
        np.testing.assert_allclose(fine[key], coarse[key], rtol=1e-5)


def test_track_velocities_are_central_differences_of_uncut_boxes():
    rows = np.array([[f, 7, 10 + 3 * f, 40, 12, 12, 1, 16 + 3 * f, 46] for f in range(5)], float)
    v = track_velocities(rows, (100, 200))
    assert v[:, 0].tolist() == [1, 2, 3]  # the first and last frames have no two neighbours
    np.testing.assert_allclose(v[:, 3:5], [[3, 0]] * 3)
    near_edge = rows.copy()
    near_edge[4, 2] = 188.5  # its box now reaches the frame's right border
    assert track_velocities(near_edge, (100, 200))[:, 0].tolist() == [1, 2]


def test_the_tracks_field_meets_the_solvers_in_a_shear_flow():
    shape = (200, 300)

    def shear(cx, cy):
        return 1.0 + 2.0 * cy / shape[0], 0.3 * np.sin(cx / 40.0)

    sums, rows = _flow(shape, shear)
    m = velocity_metrics(rows, sums, shape, steps_per_frame=1, bin_px=25, pool=2)
    assert m["bins_compared"] >= 6
    assert m["relative_rms"] < 0.02  # the same droplets, spread over the bins as their nodes are
    # a wrong speed is seen: the tracks read 10 % fast
    fast = rows.copy()
    for k in np.unique(rows[:, 1]):
        own = rows[:, 1] == k
        ahead = 0.1 * (rows[own, 7] - rows[own, 7][0])
        fast[own, 2] += ahead
        fast[own, 7] += ahead
    assert velocity_metrics(fast, sums, shape, steps_per_frame=1, bin_px=25, pool=2)["relative_rms"] > 0.05


def test_tracked_field_counts_the_droplet_frames_covering_a_bin():
    rows = np.array([[f, 1, 10, 10, 20, 20, 1, 20, 20] for f in range(4)], float)
    field = tracked_field(rows, (50, 50), 50)
    assert field["samples"][0, 0] == 2 and np.isclose(field["vx"][0, 0], 0.0)


def test_events_along_the_channel():
    assert events_along([0, 10, 60, 149.4, 400], width=150, bin_px=50).tolist() == [2, 1, 2]


def test_pipelines_track_draws_no_field_of_one_bin():
    """A droplet as large as the frame fills one bin of twice its size: no field to draw (pipelines.track_report)."""
    from pipelines.track_report import _velocity_field

    big = np.array([[f, 1, 100 + f, 150, 350, 350, 1, 275 + f, 325] for f in range(12)], float)
    assert _velocity_field(big, (726, 608)) is None
    small = np.array(
        [[f, k, 20 + 4 * f, 20 + 60 * k, 30, 30, 1, 35 + 4 * f, 35 + 60 * k] for f in range(12) for k in range(3)]
    )
    assert _velocity_field(small, (200, 200)) is not None


def test_a_bin_the_phase_field_barely_reaches_is_not_compared():
    """The tracks' ellipses cover a bin in 40 frames, the solver's dispersed phase one node of it in one: that
    bin has no exact mean to compare with (one node's velocity) and is left out; the bin both sides fill
    agrees."""
    frames, spf = 60, 100
    rows = np.array([[f, 1, 20 + 0.5 * f, 15, 20, 20, 1, 30 + 0.5 * f, 25] for f in range(frames)], float)
    sums = np.zeros((frames, 3, 2, 4))
    sums[:, 0, :, :2] = 100.0
    sums[:, 1, :, :2] = 100.0 * 0.5 / spf  # the droplet's own velocity, 0.5 px a frame
    sums[30, 0, 0, 2], sums[30, 1, 0, 2] = 1.0, 5.0 / spf  # one node, in one frame, ten times as fast
    assert (tracked_field(rows, (50, 100), 50)["samples"] >= 20).all()  # both bins hold enough samples
    m = velocity_metrics(rows, sums, (50, 100), spf, bin_px=25)
    assert m["bins_compared"] == 1 and m["relative_rms"] < 1e-6

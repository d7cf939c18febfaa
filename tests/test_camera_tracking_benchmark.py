"""benchmarks.camera_tracking's videos: the identities they are scored against are where the objects are."""

import numpy as np

from benchmarks.camera_tracking import (
    FLOWING,
    VISIBLE,
    flowing_video,
    particle_video,
    without_ignored,
    without_unlisted_at_top_and_bottom,
)


def test_a_flowing_look_slides_past_with_its_boxes_and_identities():
    video, truth, ignored = flowing_video("channel droplets", 0, 6)
    (_, (h, w), diameter, speed) = FLOWING["channel droplets"]
    assert video.shape == (6, h, w) and video.dtype == np.uint8
    x0 = np.floor(speed * np.arange(6))
    shift = int(x0[3])  # frame 3 is frame 0 moved left, in fresh noise (2 grey levels rms each)
    assert np.abs(video[3, :, : w - shift].astype(float) - video[0, :, shift:]).mean() < 4
    assert (
        np.abs(video[3].astype(float) - video[0]).mean()
        > 2 * np.abs(video[3, :, : w - shift] - video[0, :, shift:].astype(float)).mean()
    )
    followed = 0
    for i in np.unique(truth[:, 1]):
        mine = truth[truth[:, 1] == i]
        whole = mine[(mine[:, 2] > 0) & (mine[:, 2] + mine[:, 4] < w - 1)]
        followed += len(whole) > 1
        # an uncut droplet moves left by the window's whole-pixel steps, its size unchanged
        np.testing.assert_allclose(np.diff(whole[:, 2]), -np.diff(x0[whole[:, 0].astype(int)]))
        assert np.all(np.abs(whole[:, 4] - diameter) < 2)
    assert followed >= 3
    # every object in a frame is there by half its width at least; thinner slivers are ignored, not truth
    assert np.all(truth[:, 4] >= VISIBLE * diameter - 1) and np.all(ignored[:, 4] < VISIBLE * diameter + 1)


def test_brownian_particles_keep_their_identities_and_track_rows_on_slivers_are_left_out():
    video, truth, ignored = particle_video(0, 4)
    assert len(video) == 4 and len(ignored) == 0
    assert sorted(np.unique(truth[:, 1]).tolist()) == [1, 2, 3, 4, 5] and len(truth) == 20
    rows = np.array([[0, 1, 0, 10, 5, 20, 0.9, 2, 20], [0, 2, 50, 50, 20, 20, 0.9, 60, 60]], float)
    sliver = np.array([[0, 7, -0.5, 10, 5.5, 20]])
    np.testing.assert_array_equal(without_ignored(rows, sliver), rows[1:])


def test_a_track_box_cut_by_the_top_or_bottom_counts_only_on_a_listed_object():
    truth = np.array([[0, 1, 10, 80, 20, 19.5]])  # a listed bubble cut by the bottom of a 100 px frame
    rows = np.array(
        [
            [0, 1, 10, 80, 20, 19.5, 0.9, 20, 90],  # on it: kept
            [0, 2, 50, 85, 30, 14.5, 0.9, 65, 92],  # a bubble whose centre is below the frame: left out
            [0, 3, 50, 40, 20, 20, 0.9, 60, 50],  # inside the frame, on nothing listed: kept (a false positive)
        ]
    )
    np.testing.assert_array_equal(without_unlisted_at_top_and_bottom(rows, truth, 100)[:, 1], [1, 3])


def test_the_mixed_exposure_videos_dim_three_frames_of_six_and_keep_the_identities():
    from benchmarks.camera_tracking import DIMMED_GAIN, with_dimmed

    video = np.full((12, 8, 8), 200, np.uint8)
    truth = np.array([[0, 1, 1.0, 1.0, 4.0, 4.0]])
    (name, _, steady, t0, _), (dimmed_name, _, dimmed, t1, _) = with_dimmed([("foam", 0, video, truth, None)], True)
    assert (name, dimmed_name) == ("foam", "foam, dimmed") and steady is video and t1 is t0
    low = round(200 * DIMMED_GAIN)
    assert [int(f[0, 0]) for f in dimmed[:6]] == [200, 200, 200, low, low, low]
    assert len(list(with_dimmed([("foam", 0, video, truth, None)], False))) == 1

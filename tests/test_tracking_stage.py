"""The tracking stage (pipelines.tracking_stage): DeepSORT over a whole run, offline."""

import numpy as np

from pipelines.sources import ArraySource
from pipelines.tracking_stage import rows_array, track_all


def _run(backfill):
    """Two droplets crossing the frame at 5 px per frame, and one spurious box in frame 3 only."""
    frames = np.full((12, 96, 160), 20, np.uint8)
    dets = []
    for k in range(12):
        d = [[10 + 5 * k, 20, 16, 16, 0.99], [100 - 5 * k, 60, 16, 16, 0.98]]
        if k == 3:
            d.append([140, 5, 10, 10, 0.6])
        dets.append(np.array(d, float))
    return rows_array(track_all(ArraySource(frames), dets, None, False, backfill=backfill)[0])


def test_confirmed_tracks_start_at_their_first_detection_and_dead_tentative_ones_are_not_written():
    online, offline = _run(False), _run(True)
    # DeepSORT (n_init 3) holds a new track back for two frames
    assert sorted(set(online[:, 0].astype(int))) == list(range(2, 12))
    assert len(offline) == 24 and sorted(set(offline[:, 0].astype(int))) == list(range(12))
    for i in np.unique(offline[:, 1]):
        mine = offline[offline[:, 1] == i]
        assert len(mine) == 12 and np.all(np.abs(np.diff(mine[:, 2])) == 5)  # one droplet, every frame
    np.testing.assert_array_equal(offline[offline[:, 0] >= 2], online)  # the online rows unchanged
    assert not np.any(offline[:, 2] == 140)  # the one-frame box never became a track
    assert np.all(np.diff(offline[:, 0]) >= 0)  # rows in frame order


def test_camera_frames_keep_the_detectors_boxes_where_a_droplet_touches_a_bright_wall():
    """A droplet pressed on a wall of the droplets' grey: one region by the solver's labelling rule."""
    frames = np.full((6, 80, 120), 20, np.uint8)
    frames[:, 25:55, 80:95] = 230  # a post of the channel's wall, as bright as the droplet
    yy, xx = np.mgrid[:80, :120]
    frames[:, (yy - 40) ** 2 + (xx - 68) ** 2 <= 12**2] = 230  # a droplet of 25 px touching it
    box = [55.5, 27.5, 25.0, 25.0]
    dets = [np.array([box + [0.9]]) for _ in frames]

    def boxes(phase_fraction):
        rows = rows_array(track_all(ArraySource(frames), dets, None, False, phase_fraction=phase_fraction)[0])
        return rows[:, 2:6]

    np.testing.assert_array_equal(boxes(False), np.tile(box, (6, 1)))  # the detector's box, every frame
    assert np.all(boxes(True)[:, 2] > 35)  # the solver's rule: the droplet and the post beside it

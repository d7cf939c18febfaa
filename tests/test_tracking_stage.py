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

"""A track's short gaps bridged (vision.track.gaps), on the rows pipelines.tracking_stage writes."""

import numpy as np

from vision.track.gaps import GAP_CONFIDENCE, MAX_GAP, bridged


def _row(frame, track, x, conf=0.9):
    return (frame, track, x, 10.0, 8.0, 8.0, conf, x + 4.0, 14.0)


def test_a_gap_of_two_frames_is_filled_on_the_line_between_its_rows():
    rows = [_row(0, 1, 0.0), _row(1, 1, 3.0), _row(4, 1, 12.0), _row(0, 2, 50.0), _row(1, 2, 50.0)]
    out = bridged(rows)
    one = [r for r in out if r[1] == 1]
    assert [r[0] for r in one] == [0, 1, 2, 3, 4]
    assert np.allclose([r[2] for r in one], [0, 3, 6, 9, 12]) and np.allclose([r[7] for r in one], [4, 7, 10, 13, 16])
    assert [r[6] for r in one] == [0.9, 0.9, GAP_CONFIDENCE, GAP_CONFIDENCE, 0.9]
    assert out == sorted(out, key=lambda r: (r[0], r[1])) and len([r for r in out if r[1] == 2]) == 2


def test_a_longer_gap_and_a_track_that_ends_stay_as_they_are():
    rows = [_row(0, 1, 0.0), _row(MAX_GAP + 2, 1, 9.0), _row(0, 2, 30.0)]
    assert bridged(rows) == sorted(rows, key=lambda r: (r[0], r[1]))
    assert bridged([]) == [] and bridged(rows, max_gap=0) == rows


def test_a_camera_video_with_a_frame_missing_keeps_its_track_whole_and_the_solvers_frames_are_not_bridged():
    from pipelines.sources import ArraySource
    from pipelines.tracking_stage import track_all

    frames = np.zeros((6, 40, 60), np.uint8)
    for k in range(6):
        frames[k, 12:28, 5 + 4 * k : 21 + 4 * k] = 200
    det = [np.array([[4.5 + 4 * k, 11.5, 16.0, 16.0, 0.9]]) for k in range(6)]
    det[3] = np.zeros((0, 5))  # the detector misses the droplet in frame 3
    source = ArraySource(frames, name="video")
    camera, _, _ = track_all(source, det, progress=False, phase_fraction=False)
    assert [r[0] for r in camera] == [0, 1, 2, 3, 4, 5] and len({r[1] for r in camera}) == 1
    assert camera[3][6] == GAP_CONFIDENCE and np.isclose(camera[3][2], 4.5 + 12)
    solver, _, _ = track_all(source, det, progress=False, phase_fraction=True)
    assert [r[0] for r in solver] == [0, 1, 2, 4, 5]

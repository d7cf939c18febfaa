"""DeepSORT tracker: Kalman filter by hand, gating, cascade priority, synthetic scenes."""

import numpy as np
import pytest

from vision.conventions import iou_matrix
from vision.track.kalman_filter import CHI2INV95, KalmanFilter
from vision.track.linear_assignment import matching_cascade
from vision.track.mot_io import read_mot, write_tracks
from vision.track.tracker import Tracker


def test_kalman_predict_and_update_match_hand_computation():
    kf = KalmanFilter()
    z0 = np.array([[100.0, 50.0, 1.0, 20.0]])
    mean, cov = kf.initiate(z0)
    h = 20.0
    # initial std: 2/20 h for position and height, 10/160 h for velocities
    assert np.allclose(np.diag(cov[0])[[0, 1, 3]], (2 * h / 20) ** 2)
    assert np.allclose(np.diag(cov[0])[[4, 5, 7]], (10 * h / 160) ** 2)
    mean[0, 4] = 3.0  # moving right at 3 px/frame
    mp, cp = kf.predict(mean, cov)
    assert mp[0, 0] == pytest.approx(103.0)
    # P' = F P F^T + Q: var(x) = P_xx + P_vv + q_x
    assert cp[0, 0, 0] == pytest.approx(cov[0, 0, 0] + cov[0, 4, 4] + (h / 20) ** 2)
    assert cp[0, 0, 4] == pytest.approx(cov[0, 4, 4])
    # scalar update of x alone: K = P'_xx / (P'_xx + r), r = (h/20)^2
    z = np.array([[105.0, 50.0, 1.0, 20.0]])
    mu, cu = kf.update(mp, cp, z)
    K = cp[0, 0, 0] / (cp[0, 0, 0] + (h / 20) ** 2)
    assert mu[0, 0] == pytest.approx(103.0 + K * 2.0)
    assert cu[0, 0, 0] == pytest.approx((1 - K) * cp[0, 0, 0])


def test_gating_removes_a_far_candidate():
    kf = KalmanFilter()
    mean, cov = kf.initiate(np.array([[100.0, 50.0, 1.0, 20.0]]))
    mean, cov = kf.predict(mean, cov)
    d = kf.gating_distance(mean, cov, np.array([[101.0, 50.5, 1.0, 20.0], [140.0, 50.0, 1.0, 20.0]]))
    assert d[0, 0] < CHI2INV95[4] < d[0, 1]


def test_cascade_prefers_most_recently_updated_track():
    # two tracks compete for one detection at equal cost; the one seen 1 frame ago wins
    cost = np.array([[0.1], [0.1]])
    tsu = np.array([3, 1])
    matches, unmatched, free = matching_cascade(cost, 0.2, tsu, depth=30)
    assert matches.tolist() == [[1, 0]] and unmatched.tolist() == [0] and len(free) == 0


# ---------------------------------------------------------------- scenes
def run_scene(paths, size=20.0, noise=0.5, miss=None, false_pos=0, seed=0, tracker=None, features=None):
    """paths: (T, N, 2) centres. Returns per-object list of assigned track ids per frame (-1 = none)."""
    rng = np.random.default_rng(seed)
    tracker = tracker or Tracker()
    T, N, _ = paths.shape
    assigned = -np.ones((T, N), int)
    for t in range(T):
        present = np.ones(N, bool) if miss is None else ~miss[t]
        c = paths[t, present] + rng.normal(0, noise, (present.sum(), 2))
        boxes = np.column_stack([c - size / 2, np.full((len(c), 2), size)])
        if false_pos:
            fp = rng.uniform(0, 300, (false_pos, 2))
            boxes = np.vstack([boxes, np.column_stack([fp, np.full((false_pos, 2), size)])])
        out = tracker.step(boxes, None, None if features is None else features(t, present, len(boxes)))
        if not out:
            continue
        tb = np.array([o.box for o in out])
        truth = np.column_stack([paths[t] - size / 2, np.full((N, 2), size)])
        iou = iou_matrix(truth, tb)
        for n in range(N):
            k = int(np.argmax(iou[n]))
            if iou[n, k] >= 0.5:
                assigned[t, n] = out[k].track_id
    return assigned


def id_switches_and_fragments(assigned):
    switches = frags = 0
    for col in assigned.T:
        seen = col[col >= 0]
        switches += int(np.sum(seen[1:] != seen[:-1]))
        tracked = col >= 0
        first = np.argmax(tracked) if tracked.any() else len(col)
        frags += int(np.sum(tracked[first:-1] & ~tracked[first + 1 :]))
    return switches, frags


def test_parallel_lanes_keep_their_identities():
    T, N = 60, 5
    t = np.arange(T)[:, None]
    paths = np.stack([10 + 4.0 * t + np.zeros((1, N)), 30 + 40.0 * np.arange(N)[None] + 0 * t], axis=2)
    a = run_scene(paths, noise=0.7, false_pos=1)
    sw, fr = id_switches_and_fragments(a[5:])
    assert sw == 0 and fr == 0
    assert (a[5:] >= 0).mean() > 0.98


def test_crossing_paths_switch_at_most_once():
    T = 80
    t = np.arange(T, dtype=float)
    p1 = np.stack([20 + 3 * t, 20 + 2 * t], axis=1)
    p2 = np.stack([20 + 3 * t, 180 - 2 * t], axis=1)
    a = run_scene(np.stack([p1, p2], axis=1), size=16, noise=0.4)
    sw, _ = id_switches_and_fragments(a[5:])
    assert sw <= 2  # one swap at the crossing counts for both objects


def test_dense_packed_lattice_moving_together():
    gx, gy = np.meshgrid(np.arange(8) * 22.0, np.arange(6) * 22.0)
    base = np.stack([gx.ravel(), gy.ravel()], axis=1) + 20
    T = 50
    paths = base[None] + np.stack([2.5 * np.arange(T), 0.3 * np.sin(np.arange(T) / 5)], axis=1)[:, None, :]
    a = run_scene(paths, size=20, noise=0.5)
    sw, fr = id_switches_and_fragments(a[5:])
    assert sw <= 1 and fr <= 1
    assert (a[5:] >= 0).mean() > 0.97


@pytest.mark.parametrize("k", [3, 10, 25])
def test_identity_survives_a_miss_shorter_than_max_age(k):
    T = 40 + k
    t = np.arange(T, dtype=float)
    paths = np.stack([20 + 2 * t, 60 + 0 * t], axis=1)[:, None, :]
    miss = np.zeros((T, 1), bool)
    miss[15 : 15 + k] = True
    a = run_scene(paths, noise=0.2, miss=miss)
    ids = set(a[:, 0][a[:, 0] >= 0])
    assert len(ids) == 1


def test_appearance_features_are_accepted_and_keep_ids():
    rng = np.random.default_rng(1)
    N = 4
    feats = rng.normal(size=(N, 16))
    feats /= np.linalg.norm(feats, axis=1, keepdims=True)

    def features(t, present, n_boxes):
        f = feats[present] + rng.normal(0, 0.02, (present.sum(), 16))
        f = np.vstack([f, rng.normal(size=(n_boxes - len(f), 16))])
        return f / np.linalg.norm(f, axis=1, keepdims=True)

    T = 50
    t = np.arange(T)[:, None]
    paths = np.stack([10 + 3.0 * t + np.zeros((1, N)), 30 + 40.0 * np.arange(N)[None] + 0 * t], axis=2)
    a = run_scene(paths, features=features)
    assert id_switches_and_fragments(a[5:]) == (0, 0)


def test_mot_and_csv_outputs(tmp_path):
    rows = [(0, 1, 10.0, 20.0, 5.0, 6.0, 0.9), (1, 1, 11.0, 20.0, 5.0, 6.0, 0.8)]
    write_tracks(rows, tmp_path / "t.txt", tmp_path / "t.csv")
    mot = read_mot(tmp_path / "t.txt")
    assert mot.shape == (2, 10) and mot[0, 0] == 1 and mot[1, 2] == 11.0
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0] == "frame,track_id,x,y,w,h,cx,cy" and lines[1].startswith("0,1,10.00,20.00")
    assert lines[1].endswith("12.500,23.000")


def test_tracks_name_the_detection_they_were_associated_with():
    tracker = Tracker(n_init=1)
    for k in range(5):
        boxes = np.array([[200.0 - 3 * k, 50, 20, 20], [10.0 + 5 * k, 10, 20, 20]])
        live = tracker.step(boxes[::-1] if k % 2 else boxes)
        for t in live:
            d = (boxes[::-1] if k % 2 else boxes)[t.detection]
            assert abs(d[0] - t.box[0]) < 3  # the same droplet as the filtered box
    assert {t.detection for t in tracker.tracks} == {0, 1}


def _growing_droplet(kalman):
    """One droplet growing out of an inlet (box anchored at x = 0, aspect 0.3 -> 1.25), then leaving.

    Returns (track ids it got, predicted box width just before its last growth frame).
    """
    tracker = Tracker(kalman=kalman)
    ids, x, predicted_w = [], 0.0, None
    widths = [12.0, 20.0, 30.0, 40.0, 50.0]
    for t in range(25):
        if t < len(widths):
            w = widths[t]
        else:
            x += 6.0
        if t == len(widths) - 1:
            tracker.predict()
            predicted_w = tracker.tracks[0].box[2]
            tracker.update(np.array([[x, 100.0, w, 40.0]]), np.ones(1))
            live = [tr for tr in tracker.tracks if tr.is_confirmed() and tr.time_since_update == 0]
        else:
            live = tracker.step(np.array([[x, 100.0, w, 40.0]]), np.ones(1))
        ids += [tr.track_id for tr in live]
    return set(ids), predicted_w


def test_a_droplet_growing_at_the_inlet_keeps_one_identity():
    ids, predicted_w = _growing_droplet(KalmanFilter())
    assert len(ids) == 1
    # DeepSORT's pedestrian setting (aspect velocity noise 1e-5) predicts a box that lags
    # the growth and loses the droplet
    ids_ped, predicted_w_ped = _growing_droplet(KalmanFilter(std_aspect_velocity=1e-5))
    assert len(ids_ped) > 1
    assert predicted_w > predicted_w_ped  # the box follows the growth (if slowly)


def test_droplets_faster_than_their_size_per_frame_are_confirmed_by_the_centre_stage():
    # 12 px droplets moving 8 px a frame: consecutive boxes overlap at IoU 0.2, under DeepSORT's 0.3
    T, N = 30, 3
    t = np.arange(T)[:, None]
    paths = np.stack([10 + 8.0 * t + np.zeros((1, N)), 30 + 60.0 * np.arange(N)[None] + 0 * t], axis=2)
    published = run_scene(paths, size=12, noise=0.3)
    assert (published >= 0).mean() == 0  # no track is ever confirmed
    a = run_scene(paths, size=12, noise=0.3, tracker=Tracker(max_centre_distance=0.75))
    sw, fr = id_switches_and_fragments(a[3:])
    assert sw == 0 and fr == 0 and (a[3:] >= 0).mean() > 0.95


def _inlet(frame_shape=None, features=False):
    """Droplets grown into the frame at its left edge every 10 frames (9 px wider a frame, then moving
    7 px a frame), as at the simple channel's inlet; the track id of each droplet in each frame."""
    tracker = Tracker(max_centre_distance=0.75, frame_shape=frame_shape)
    ids = {}
    for t in range(40):
        boxes, owners = [], []
        for k, born in enumerate(range(0, 40, 10)):
            age = t - born
            if age < 0:
                continue
            if age < 5:  # cut by the edge: the box grows from the border
                boxes.append([-0.5, 100.0, 9.0 * (age + 1), 40.0])
            else:
                boxes.append([-0.5 + 7.0 * (age - 4), 100.0, 45.0, 40.0])
            owners.append(k)
        feats = np.ones((len(boxes), 8)) / np.sqrt(8) if features else None
        tracker.predict()
        tracker.update(np.array(boxes), None, feats)
        det_owner = dict(enumerate(owners))
        for tid, d in zip(tracker.ids, tracker.det):
            if d >= 0:
                ids.setdefault(det_owner[int(d)], set()).add(int(tid))
    return ids


@pytest.mark.parametrize("features", [False, True], ids=["motion only", "with appearance"])
def test_droplets_growing_in_at_the_frame_edge_keep_one_track_each(features):
    edge_aware = _inlet(frame_shape=(250, 850), features=features)
    assert all(len(tracks) == 1 for tracks in edge_aware.values()), edge_aware
    assert len(set.union(*edge_aware.values())) == len(edge_aware)  # no track takes two droplets
    # the box model alone loses a droplet while its box grows faster than its centre moves
    published = _inlet(frame_shape=None, features=features)
    assert any(len(tracks) > 1 for tracks in published.values())

"""Tracking stage: DeepSORT over per-frame detections, with or without the appearance embedder, timed.

By default (``association="droplet"``) the association is droplet-aware: each
detection takes the box and centroid of the droplet it matches in the frame
(vision.track.centroid.MeasuredDroplets) and the tracker's centre-distance
stage confirms droplets faster than their size per frame; on eight held-out
scenes that raised the mean MOTA from 0.962 to 0.983 and HOTA from 0.885 to
0.957 (benchmarks.association). ``"deepsort"`` is DeepSORT as published.

Each track row also carries the droplet's centroid measured in the image
inside its box (vision.track.centroid), the position the trajectories and the
physics checks use: a box centre is off a crescent's or a bent droplet's
centre of mass by pixels. Runs are offline, so a confirmed track is written
from its first detection on (``backfill``): DeepSORT's online output holds
every new track back for n_init - 1 = 2 frames, which cost the default
simple channel 0.030 in MOTA (0.944 -> 0.974) and the tapered one 0.009
(0.942 -> 0.950) on the same detections.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from vision.conventions import iou_matrix
from vision.track.centroid import MeasuredDroplets, droplet_boxes
from vision.track.gaps import bridged
from vision.track.iou_matching import edge_touching
from vision.track.tracker import Tracker

COLUMNS = ("frame", "track_id", "x", "y", "w", "h", "confidence", "cx", "cy")
ASSOCIATIONS = ("droplet", "deepsort")  # --association: the first is the default (benchmarks.association)
CENTRE_GATE = 0.75  # track sizes: the droplet-aware stage's gate, the best of 0.75 / 1 / 1.5 on held-out scenes
#: a measured droplet whose box has at least this IoU with a detection's is the detector's (``complete``)
COVERED_IOU = 0.3
#: the confidence of a measured droplet no detection covered (``complete``): a sure droplet, a weak box
MEASURED_CONFIDENCE = 0.5


def add_association_option(parser) -> None:
    """``--association droplet|deepsort``, shared by the commands that track."""
    parser.add_argument(
        "--association",
        choices=ASSOCIATIONS,
        default=ASSOCIATIONS[0],
        help="droplet (default): detections take the box and centroid of the droplet measured in the frame, and "
        "fast tentative tracks are matched by centre distance; deepsort: DeepSORT exactly as published",
    )


def track_all(
    source,
    detections,
    embedder=None,
    progress=True,
    desc="track",
    box="detection",
    dark=False,
    backfill=True,
    association="droplet",
    complete=False,
    lineage=None,
    phase_fraction=True,
    **tracker_kw,
):
    """Run DeepSORT; return (rows, seconds embedding, seconds tracking + centroids).

    rows: (frame, track_id, x, y, w, h, confidence, cx, cy) for confirmed tracks updated in
    that frame (0-based frames); (cx, cy) is the centroid of the droplet in the box, from the
    frame's grey levels. ``box="detection"`` writes the box of the detection the track was
    associated with (default: a droplet that grows at the nozzle or accelerates after
    pinch-off is measured where it is, not where the constant-velocity Kalman state lags);
    ``box="kalman"`` writes the filtered state, as the DeepSORT reference does.
    ``source`` yields the frames (for the centroids and the embedder's crops; None: boxes alone,
    motion-only, the box centres as centroids, as ``association="deepsort"``); ``dark``: the
    droplets are darker than the continuous phase (the centroids read inverted grey levels).
    ``backfill``: when a track is confirmed, its tentative frames (the n_init - 1 frames
    DeepSORT holds a new track back) are written too, with its id: the run is offline,
    so a droplet is tracked from its first detection (False: DeepSORT's online output).
    ``association="droplet"``: each detection that matches a droplet measured in the frame by
    the solver's labelling rule (vision.track.centroid.MeasuredDroplets, IoU >= 0.5) takes that
    droplet's box and centroid before association, and the tracker's droplet-aware stage
    (``max_centre_distance`` = CENTRE_GATE) confirms droplets that move more than their size
    per frame, and its edge-aware IoU stage (``frame_shape``) follows droplets growing into the
    frame at an inlet; ``"deepsort"``: the detector's boxes and DeepSORT as published (centroids of
    the c > 1/2 regions).
    ``complete`` (with ``association="droplet"``, for frames in the solver's look only): the droplets
    measured in a frame that no detection covers (IoU < COVERED_IOU with every box: the satellites and
    slivers below the detector's reach) and the border does not cut are detections too, of confidence
    MEASURED_CONFIDENCE, so that the tracks hold every droplet a break-up or a merge involves, and the
    droplets' boxes are the solver's, over the debris they trail (MeasuredDroplets.with_debris). Camera
    frames' textures pass the labelling rule too: not for them.
    ``phase_fraction``: the frames' grey levels are the dispersed-phase fraction (the solver's frames,
    pipelines.size_distribution.reads_phase_fraction); False (camera frames): the detections keep their
    boxes, since a measured region there can be a droplet run into a dark wall or its rim, and the
    centroids are the c > 1/2 regions' as with ``association="deepsort"``, and a track's gaps of a frame or
    two are bridged (vision.track.gaps: rows of confidence 0); ``complete`` needs True.
    ``lineage``: a vision.track.region_lineage.RegionLineage fed each frame's measured droplets and the
    tracks on them as tracking goes (read it with ``lineage.events(ids of the rows)``).
    """
    if association not in ASSOCIATIONS:
        raise ValueError(f"association must be one of {ASSOCIATIONS}, not {association!r}")
    if source is None and embedder is not None:
        raise ValueError("the appearance embedder needs the frames")
    if complete and not phase_fraction:
        raise ValueError("complete=True measures the droplets by the solver's rule: it needs phase_fraction=True")
    # the droplets' own boxes need the frames, and frames whose grey levels are the phase fraction
    measured = association == "droplet" and source is not None and phase_fraction
    if association == "droplet":
        tracker_kw.setdefault("max_centre_distance", CENTRE_GATE)
        if source is not None:  # droplets entering and leaving the frame: the edge-aware IoU stage
            tracker_kw.setdefault("frame_shape", tuple(source.shape[:2]))
    if box not in ("detection", "kalman"):
        raise ValueError(f"box must be 'detection' or 'kalman', not {box!r}")
    tracker = Tracker(**tracker_kw)
    rows, t_embed, t_track = [], 0.0, 0.0
    pending: dict[int, list] = {}  # tentative track id -> its rows so far
    frames = iter(source) if source is not None else None
    for k, det in enumerate(tqdm(detections, desc=desc, unit="frame", disable=not progress, mininterval=1.0)):
        image = next(frames) if frames is not None else None
        t0 = time.perf_counter()
        droplets = MeasuredDroplets(image, dark=dark) if image is not None else None
        if complete and measured:
            droplets = droplets.with_debris()
        detected = det[:, :4]
        if measured:
            det = det.copy()
            det[:, :4] = droplet_boxes(image, det[:, :4], measured=droplets)
            if complete:
                det = with_missed_droplets(det, droplets)
        t_track += time.perf_counter() - t0
        feats = None
        if embedder is not None:  # crops of the detector's boxes, and of the droplets it missed
            t0 = time.perf_counter()
            feats = embedder(image, np.concatenate([detected, det[len(detected) :, :4]]))
            t_embed += time.perf_counter() - t0
        t0 = time.perf_counter()
        tracker.predict()
        tracker.update(det[:, :4], det[:, 4], feats)
        views = tracker.tracks  # confirmed tracks updated now are written; tentative ones held for the backfill
        shown = [t for t in views if t.time_since_update == 0 and (t.is_confirmed() or backfill and t.is_tentative())]
        boxes = np.array([det[t.detection, :4] if box == "detection" else t.box for t in shown]).reshape(-1, 4)
        if droplets is None:
            centres = boxes[:, :2] + boxes[:, 2:4] / 2
        else:
            centres = droplets.centroids_in(boxes) if measured else droplets.region_centroids(boxes)
            if lineage is not None:
                lineage.add_frame(k, droplets, [t.track_id for t in shown], boxes, centres)
        t_track += time.perf_counter() - t0
        for t, b, c in zip(shown, boxes, centres):
            row = (k, t.track_id, *b, det[t.detection, 4], *c)
            if t.is_confirmed():
                rows += pending.pop(t.track_id, [])
                rows.append(row)
            else:
                pending.setdefault(t.track_id, []).append(row)
        if pending:  # forget the tentative tracks that died
            alive = {t.track_id for t in views}
            pending = {i: r for i, r in pending.items() if i in alive}
    # tentative tracks with n_init hits when the input ended (a track confirms at its next match; one image has none)
    hits = {t.track_id: t.hits for t in tracker.tracks}
    rows += [r for i, rs in pending.items() if hits.get(i, 0) >= tracker.n_init for r in rs]
    rows.sort(key=lambda r: (r[0], r[1]))
    if not phase_fraction:  # camera frames: a frame or two the detector missed an object in, bridged
        rows = bridged(rows)
    return rows, t_embed, t_track


def track_with_lineage(source, detections, embedder=None, progress=True, **track_kw):
    """The pipelines' tracking of the solver's frames: :func:`track_all` with the droplets the detector
    missed (``complete=True``) and the region lineage read as it goes, then the droplets of a break-up or
    a merge that no track follows (a satellite that lives a frame or two) as tracks of their own
    (RegionLineage.track_untracked). Returns (rows, seconds embedding, seconds tracking, the lineage).
    """
    from vision.track.region_lineage import RegionLineage

    lineage = RegionLineage()
    rows, t_embed, t_track = track_all(
        source, detections, embedder, progress, complete=True, lineage=lineage, **track_kw
    )
    t0 = time.perf_counter()
    ids = {int(r[1]) for r in rows}
    rows = sorted(rows + lineage.track_untracked(ids, max(ids, default=0) + 1), key=lambda r: (r[0], r[1]))
    return rows, t_embed, t_track + time.perf_counter() - t0, lineage


def with_missed_droplets(det: np.ndarray, droplets) -> np.ndarray:
    """Detections (N, 5+) and the measured droplets no box covers (``complete`` of :func:`track_all`)."""
    boxes = droplets.boxes
    # a droplet the border cuts is the detector's and the edge-aware stage's (and a wall, at the frame's
    # rim, passes the labelling rule where the frame holds too few droplets to set the levels)
    keep = ~edge_touching(boxes, droplets.labels.shape)
    if len(det) and len(boxes):
        keep &= iou_matrix(boxes, det[:, :4]).max(axis=1) < COVERED_IOU
    missed = boxes[keep]
    extra = np.zeros((len(missed), det.shape[1]))
    extra[:, :4], extra[:, 4] = missed, MEASURED_CONFIDENCE
    return np.concatenate([det, extra])


def rows_array(rows) -> np.ndarray:
    """(N, 9) float array of track rows (empty-safe), columns as COLUMNS."""
    return np.asarray(rows, float).reshape(-1, len(COLUMNS))

"""The droplets' scale and look in frames nobody labelled: what ``pipelines.track`` detects at.

:func:`droplet_scale` finds the typical droplet size (given, or estimated by
the detector from the first frames: vision.detect.scale), the look that
finds the droplets most surely (the frames as they are, inverted, or with
stretched grey levels: vision.detect.look; or the detector trained on camera
looks), the resampling that brings the droplets into the 28-50 px the
detector finds best, and whether they are darker than their surroundings
(the centroids then read the inverted grey levels). The classical
segmentation (vision.detect.segment) reads the same frames, and where the
network and it disagree, the segmentation's round, steady finds are taken
over the network's (camera frames the network was not trained on). Nothing
found by either raises :class:`NothingDetectable`: a run that would only
produce an empty or spurious result stops and says so.
"""

from __future__ import annotations

import numpy as np

from vision.conventions import as_grey
from vision.detect.look import LevelledDetector, video_levels
from vision.detect.scale import (
    CANDIDATE_SCALES,
    CONFIDENT,
    DETECTABLE_MEDIAN,
    ScaledDetector,
    certainty,
    detectable,
    detector_scale,
    estimate_droplet_size,
    median_size,
)

from .sources import is_solver_frames, probe_frames


class NothingDetectable(ValueError):
    """The first frames hold no droplet the detector can find."""


#: grey levels between the continuous phase and the droplet cores under which the stretched looks are tried
LOW_CONTRAST = 150.0
#: a look within this share of the best one's certainty counts as a tie, won by the earlier (simpler) look
LOOK_TIE = 0.03


def candidate_looks(detector, probe, name="native", camera=None) -> list:
    """(name, detector) pairs to try, in order of preference.

    The detector as it is; on inverted frames (dark droplets on a bright
    background); where the first frames' contrast is under LOW_CONTRAST, on
    frames whose grey levels are stretched to the solver's (both polarities);
    and the detector trained on camera looks, if given.
    """
    out = [(name, detector), (f"{name}, inverted", LevelledDetector(detector, invert=True))]
    lo, hi = video_levels(probe)
    if hi - lo < LOW_CONTRAST:
        inv = video_levels([255 - f for f in probe])
        out.append((f"{name}, levels stretched", LevelledDetector(detector, levels=(lo, hi), smooth=1.0)))
        out.append((f"{name}, inverted, levels stretched", LevelledDetector(detector, True, inv, smooth=1.0)))
    if camera is not None:
        out.append(("camera", camera))
    return out


#: the network's finds and the segmentation's agree this well (F1 at IoU 0.5) on frames the network can read
AGREEMENT = 0.5
#: where the network finds all the segmentation's droplets (this share) and the segmentation supports
#: fewer than NETWORK_SUPPORTED of the network's confident boxes, the segmentation runs
SEGMENTATION_COVERED = 0.9
NETWORK_SUPPORTED = 0.8
#: ... and the network's unmatched boxes are this many times smaller or larger than its matched ones (median)
GAP_SIZE_RATIO = 1.25
#: the median confidence the network's finds need where the segmentation does not agree with them
UNSUPPORTED_MEDIAN = 0.95
#: the segmentation is trusted alone when its droplets are this round (median shape score) ...
SEGMENTATION_MEDIAN = 0.7
#: ... and it finds at least this many per frame
SEGMENTATION_MIN_COUNT = 1.0
#: every box counts (the segmentation's scores are shape scores, all kept ones droplets)
CONFIDENT_ANY = 0.0
#: what ``--look`` may ask for: both compared (auto), or one of them
LOOK_CHOICES = ("auto", "network", "segmentation")


def agreement(a, b, confident=CONFIDENT) -> float:
    """F1 of two looks' per-frame boxes matched one to one at IoU >= 0.5 (``a``'s of score >= ``confident`` only)."""
    tp, na, nb = _matched(a, b, confident)
    return 2.0 * tp / (na + nb) if na + nb else 0.0


def supported_share(a, b, confident=CONFIDENT) -> float:
    """The share of ``a``'s boxes (score >= ``confident``) that one of ``b``'s matches at IoU >= 0.5."""
    tp, na, _ = _matched(a, b, confident)
    return tp / na if na else 1.0


def unmatched_size_ratio(a, b, confident=CONFIDENT) -> float:
    """The median size sqrt(w h) of ``a``'s boxes that no box of ``b`` matches (IoU < 0.5) over that of the matched
    ones (per-frame box lists); 1 where either set is empty.

    Where one look also boxes what lies between the other's droplets (the plugs of continuous phase between
    rimmed droplets in a channel, a packing's interstices), those boxes are not droplet-sized; droplets the
    other look missed are sized like the ones it found.
    """
    from vision.conventions import iou_matrix

    matched, unmatched = [np.zeros(0)], [np.zeros(0)]
    for da, db in zip(a, b):
        da = np.asarray(da, float).reshape(-1, 5)
        da, db = da[da[:, 4] >= confident], np.asarray(db, float).reshape(-1, 5)
        hit = iou_matrix(da[:, :4], db[:, :4]).max(1) >= 0.5 if len(da) and len(db) else np.zeros(len(da), bool)
        size = np.sqrt(da[:, 2] * da[:, 3])
        matched.append(size[hit])
        unmatched.append(size[~hit])
    matched, unmatched = np.concatenate(matched), np.concatenate(unmatched)
    return float(np.median(unmatched) / np.median(matched)) if len(matched) and len(unmatched) else 1.0


def _matched(a, b, confident) -> tuple[int, int, int]:
    from vision.conventions import matched_pairs

    tp = na = nb = 0
    for da, db in zip(a, b):
        da = np.asarray(da).reshape(-1, 5)
        da = da[da[:, 4] >= confident]
        db = np.asarray(db).reshape(-1, 5)
        na, nb, tp = na + len(da), nb + len(db), tp + matched_pairs(da, db)
    return tp, na, nb


def _network_look(detector, probe, droplet_size, camera, name):
    """(certainty, look name, detector, size, detections) of the network's best look."""
    looks = []
    for look_name, det in candidate_looks(detector, probe, name, camera):
        size = estimate_droplet_size(det, probe).size_px if droplet_size is None else float(droplet_size)
        dets = ScaledDetector(det, detector_scale(size))(probe) if np.isfinite(size) else []
        looks.append((certainty(dets), look_name, det, size, dets))
    best = max(look[0] for look in looks)
    return next(look for look in looks if look[0] >= (1 - LOOK_TIE) * best)


def out_of_focus(frames, detections) -> bool:
    """Whether the median of the confident boxes' :func:`vision.detect.segment.defocus` in ``frames`` is over 1."""
    from vision.detect.segment import defocus, flatten, without_overlay

    widths = [
        defocus(flatten(without_overlay(as_grey(f))), d[d[:, 4] >= CONFIDENT]) for f, d in zip(frames, detections)
    ]
    widths = np.concatenate(widths + [np.zeros(0)])
    return bool(len(widths) and np.median(widths) > 1.0)


def _segmentation_trusted(choice) -> bool:
    scores = np.concatenate([d[:, 4] for d in choice.detections] + [np.zeros(0)])
    per_frame = len(scores) / max(1, len(choice.detections))
    return bool(choice.quality > 0 and per_frame >= SEGMENTATION_MIN_COUNT and np.median(scores) >= SEGMENTATION_MEDIAN)


def droplet_scale(
    detector, source, droplet_size=None, camera=None, name="native", look="auto", probe=None
) -> tuple[object, dict]:
    """(detector, settings): the look to detect in, the droplet size (given or estimated) and the scale.

    The network (each of :func:`candidate_looks`, the most certain winning,
    ties within LOOK_TIE to the earlier) and the classical segmentation
    (vision.detect.segment: the hypothesis whose droplets are roundest and
    steadiest) both read the first frames. Where the network's confident
    boxes and the segmentation's agree (F1 >= AGREEMENT), the network runs:
    the two see the same droplets, the network's boxes track best. Where they
    do not, the network's confident boxes are landing on what the
    segmentation finds no round object in (texture, walls) or missing what it
    finds, and the segmentation runs if its droplets are round
    (SEGMENTATION_MEDIAN) and present in every frame on average; otherwise
    the network's look does, if it is detectable, surer than on texture
    (UNSUPPORTED_MEDIAN) and its objects in focus (:func:`out_of_focus`). ``look`` forces one
    ("network", "segmentation"). Raises NothingDetectable when neither finds
    droplets. ``probe``: the first frames (sources.probe_frames) where the caller has read them already.
    """
    from vision.detect.segment_look import SegmentationDetector, choose_hypothesis, segmentation_scale

    if look not in LOOK_CHOICES:
        raise ValueError(f"look {look!r}: expected one of {', '.join(LOOK_CHOICES)}")
    probe = probe_frames(source) if probe is None else probe
    net = _network_look(detector, probe, droplet_size, camera, name) if look != "segmentation" else None
    seg = choose_hypothesis(probe) if look != "network" else None
    agree = agreement(net[4], seg.detections) if net is not None and seg is not None else float("nan")
    # the network alone, where the segmentation does not see what it sees, must be surer than where it does:
    # it boxes mottled backgrounds confidently, though less surely than droplets (docs/real-images.md)
    alone = seg is not None and not agree >= AGREEMENT
    net_ok = net is not None and np.isfinite(net[3]) and detectable(net[4], UNSUPPORTED_MEDIAN if alone else None)
    # ... and its objects in focus, as the segmentation's must be: a defocused smudge of dust in an empty
    # channel is boxed at 1.00 in some look, but its grey level ramps over more than a droplet's edge does
    net_ok = net_ok and not (alone and out_of_focus(probe, net[4]))
    seg_ok = seg is not None and _segmentation_trusted(seg)
    # where the segmentation's round droplets are all among the network's, the network's many others are
    # what a rimmed droplet's look also fits: the plugs of continuous phase between droplets in a channel
    extra = seg_ok and net_ok and supported_share(seg.detections, net[4], CONFIDENT_ANY) >= SEGMENTATION_COVERED
    extra = extra and supported_share(net[4], seg.detections) < NETWORK_SUPPORTED
    # ... unless those others are sized like the droplets both see: droplets the segmentation missed (a dense
    # emulsion), not the gaps between droplets
    extra = extra and abs(np.log(unmatched_size_ratio(net[4], seg.detections))) >= np.log(GAP_SIZE_RATIO)
    use_segmentation = seg_ok and (not net_ok or not agree >= AGREEMENT or extra)
    if droplet_size is None:
        origin = f"estimated from {len(probe)} frames"
        where = f"at any scale from {CANDIDATE_SCALES[0]}x to {CANDIDATE_SCALES[-1]}x"
    else:
        origin, where = "given", f"with {droplet_size:g} px droplets"
    if use_segmentation:
        boxes = np.concatenate(seg.detections)
        size = median_size(boxes) if droplet_size is None else float(droplet_size)
        segmenter = SegmentationDetector(seg.hypothesis, seg.partners)
        scale = segmentation_scale(size)
        # averaged down, thin rims may fade: the smaller frames are used only where they find the same droplets
        if scale < 1.0 and agreement(seg.detections, ScaledDetector(segmenter, scale)(probe), CONFIDENT_ANY) < 0.9:
            scale = 1.0
        partners = "".join(f" + {p.name.removeprefix('segmentation, ')}" for p in seg.partners)
        return segmenter, {
            "detector": seg.hypothesis.name + partners,
            "droplet_size_px": round(size, 2),
            "droplet_size_from": origin,
            "scale": scale,
            "dark_droplets": dark_droplets(probe, seg.detections, threshold=0.0),
            "agreement": None if np.isnan(agree) else round(agree, 3),
        }
    if not net_ok:
        raise NothingDetectable(
            f"{source.path}: no droplets the detector can find in "
            + ("the image " if len(probe) == 1 else f"the first {len(probe)} frames ")
            + f"{where} "
            f"(confidence >= {CONFIDENT}, median >= {DETECTABLE_MEDIAN})"
            + (", nor round objects the segmentation finds in every frame" if seg is not None else "")
            + "; too little contrast, no droplets yet, or not droplets"
            + ("; --droplet-size PX sets the scale" if droplet_size is None else "")
        )
    _, chosen, det, size, dets = net
    return det, {
        "detector": chosen,
        "droplet_size_px": round(size, 2),
        "droplet_size_from": origin,
        "scale": detector_scale(size),
        "dark_droplets": dark_droplets(probe, dets),
        "agreement": None if np.isnan(agree) else round(agree, 3),
    }


def grows_rims(settings: dict, source) -> bool:
    """Whether the detections of ``source`` read as ``settings`` say are grown through the objects' dark rims
    (vision.detect.rims): camera frames (not a frames file of the solver) that the shipped native network
    reads, in any of its looks; the camera-look network and the segmentation box the rims themselves."""
    return not is_solver_frames(source) and str(settings.get("detector", "")).startswith("native")


def video_detector(detector, settings: dict, source, own_weights: bool = False, probe=None):
    """What detects every frame of ``source``: ``detector`` on frames resampled by the scale ``settings``
    chose (vision.detect.scale.ScaledDetector), its boxes grown through the objects' rims where
    :func:`grows_rims` says (vision.detect.rims.RimGrown; not the user's ``own_weights``), and camera frames
    (not a frames file of the solver, whose grey levels are the phase fraction) brought to the exposure of
    the first frames (vision.detect.exposure; ``probe``: those frames, where the caller has them)."""
    from vision.detect.exposure import ExposureMatched, reference_deciles
    from vision.detect.rims import RimGrown
    from vision.detect.scale import ScaledDetector

    run = ScaledDetector(detector, settings["scale"])
    if not own_weights and grows_rims(settings, source):
        run = RimGrown(run)
    if is_solver_frames(source):
        return run
    return ExposureMatched(run, reference_deciles(probe_frames(source) if probe is None else probe))


def dark_droplets(frames, detections, threshold=CONFIDENT) -> bool:
    """Whether the droplets are darker than their surroundings (brightfield), from confident boxes' centres."""
    inside, frame_median = [], []
    for f, d in zip(frames, detections):
        f = as_grey(f)
        d = d[d[:, 4] >= threshold]
        h, w = f.shape
        cx = np.clip(np.round(d[:, 0] + d[:, 2] / 2).astype(int), 0, w - 1)
        cy = np.clip(np.round(d[:, 1] + d[:, 3] / 2).astype(int), 0, h - 1)
        inside.append(f[cy, cx].astype(float))
        frame_median.append(np.median(f))
    inside = np.concatenate(inside)
    return bool(len(inside) and np.median(inside) < np.median(frame_median))

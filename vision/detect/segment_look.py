"""The classical segmentation as a look of its own: the hypothesis a video's frames fit, and the detector.

:func:`choose_hypothesis` runs every hypothesis of vision.detect.segment on
a few frames, combines each one's finds with the others' (what lies inside
a larger droplet is its contents; an object two hypotheses see has the outer
outline), and keeps the one whose droplets are roundest and steadiest in
number. :class:`SegmentationDetector` then detects every frame as the
choice saw the first ones, with the partner hypotheses it used.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..conventions import as_grey
from .segment import CONTAINER_AREA, HYPOTHESES, Hypothesis, centred_inside, flatten, segment, without_overlay

#: droplets larger than this (px) are segmented on frames averaged down to it (vision.detect.scale.resample)
SEGMENTATION_SIZE_PX = 24.0
#: and never by more than this: a droplet's rim (2-4 px) must stay a pixel wide
MIN_SEGMENTATION_SCALE = 0.5
#: a container of contents: at least this shape score, this many times a median box's area, holding this many
CONTAINER_SCORE = 0.8
CONTAINER_MIN_HELD = 3
#: a partner hypothesis detects beside the chosen one where it changed this share of its probe finds
PARTNER_SHARE = 0.2
#: the outer outline of an object two looks see is at most this many times the inner one's size
OUTLINE_GROWTH = 2.0
#: how much an unsteady count costs a hypothesis: its quality times 1 - STEADINESS_WEIGHT (1 - steadiness);
#: a flow's count may jump (a burst of droplets, a frame between trains), so it weighs, never vetoes
STEADINESS_WEIGHT = 0.5


@dataclasses.dataclass
class Choice:
    """The hypothesis that fits a few frames, what it found there and how surely."""

    hypothesis: Hypothesis
    detections: list  # (N, 5) per frame
    quality: float  # summed shape scores per frame, times the count's steadiness
    steadiness: float  # in [0, 1] (:func:`steadiness`)
    partners: tuple = ()  # the hypotheses whose outlines or containers the detections use


def steadiness(counts) -> float:
    """How steady per-frame counts are, in [0, 1]: 1 minus their spread beyond Poisson's, over their mean.

    Droplets flowing through a field of view come and go (a Poisson count,
    spread sqrt(mean)); finds in noise and texture jump far beyond that.
    """
    c = np.asarray(counts, float)
    if not len(c) or c.mean() == 0:
        return 0.0
    excess = max(0.0, c.std() - np.sqrt(c.mean()))
    return float(np.clip(1.0 - excess / c.mean(), 0.0, 1.0))


def combined(boxes: np.ndarray, other_looks, used: dict | None = None, outlines: bool = True) -> np.ndarray:
    """One look's boxes with what other looks say of the same objects: contents out, outer outlines in
    (unless not ``outlines``: the look found its objects' outlines itself)."""
    boxes = without_contents(boxes, other_looks, used)
    return outer_outlines(boxes, other_looks, used) if outlines else boxes


def choose_hypothesis(frames, hypotheses=HYPOTHESES) -> Choice:
    """The hypothesis whose droplets in ``frames`` are roundest and steadiest in number.

    Each hypothesis's finds are first combined with the others' (contents
    inside a larger droplet out, an object's outer outline in: see
    :func:`combined`); the hypotheses whose boxes changed PARTNER_SHARE of
    its finds are the choice's ``partners``, which detect beside it on every
    frame.
    Quality = the summed shape score per frame, lowered by up to half where
    the count is unsteady (STEADINESS_WEIGHT); texture, walls and noise give
    few round components and counts that jump from frame to frame, droplets
    many round ones and a steadier count.
    """
    grey = [without_overlay(as_grey(f)) for f in frames]
    flats = [flatten(g) for g in grey]
    found = {hyp: [segment(g, hyp, fl) for g, fl in zip(grey, flats)] for hyp in hypotheses}
    best = None
    for hyp, dets in found.items():
        others = [h for h in found if h != hyp]
        used: dict = {}
        raw = sum(len(d) for d in dets)
        outlines = not hyp.ringed  # a particle's ring is its outline; another look's larger box is not
        dets = [combined(d, [found[o][k] for o in others], used, outlines) for k, d in enumerate(dets)]
        steady = steadiness([len(d) for d in dets])
        quality = float(np.mean([d[:, 4].sum() for d in dets])) * (1.0 - STEADINESS_WEIGHT * (1.0 - steady))
        if best is None or quality > best.quality:
            # a partner costs a segmentation a frame: kept where it changes a good share of the finds
            partners = tuple(others[i] for i, n in sorted(used.items()) if n >= PARTNER_SHARE * raw)
            best = Choice(hyp, dets, quality, steady, partners)
    return best


def outer_outlines(boxes: np.ndarray, other_looks, used: dict | None = None) -> np.ndarray:
    """``boxes``, each replaced by the larger box another look finds round the same object, if any.

    A cell's interior inside its rim, a bubble's dark disc seen strictly and
    faintly: two looks see one object, and its outline is the outer one (a
    particle's bright core finds its dark ring itself: ``Hypothesis.ringed``). A
    box of another look is the same object's when it holds the box entirely,
    is centred within a tenth of its size of it, and is at most
    OUTLINE_GROWTH times as wide. ``used`` counts, by the index of each
    look, the boxes it gave an outline to.
    """
    if not len(boxes):
        return boxes
    out = boxes.copy()
    cx, cy = boxes[:, 0] + boxes[:, 2] / 2, boxes[:, 1] + boxes[:, 3] / 2
    size = np.sqrt(boxes[:, 2] * boxes[:, 3])
    for index, other in enumerate(other_looks):
        for x, y, w, h, score in other:
            if score < CONTAINER_SCORE:
                continue
            centred = np.hypot(x + w / 2 - cx, y + h / 2 - cy) < 0.1 * size
            holds = (x <= out[:, 0] + 0.5) & (y <= out[:, 1] + 0.5)
            holds &= (x + w >= out[:, 0] + out[:, 2] - 0.5) & (y + h >= out[:, 1] + out[:, 3] - 0.5)
            grows = (w * h > out[:, 2] * out[:, 3]) & (np.sqrt(w * h) <= OUTLINE_GROWTH * size)
            k = centred & holds & grows
            out[k, :4] = (x, y, w, h)
            if k.any() and used is not None:
                used[index] = used.get(index, 0) + int(k.sum())
    return out


def without_contents(boxes: np.ndarray, other_looks, used: dict | None = None) -> np.ndarray:
    """``boxes`` with what lies inside a larger droplet another look found taken out (beads, cells, specks).

    A droplet holding beads is one object: where a confident box of another
    look (score >= CONTAINER_SCORE, CONTAINER_AREA times the median box's
    area) holds at least CONTAINER_MIN_HELD of ``boxes``' centres inside its
    ellipse, those boxes are contents and the container counts instead.
    ``used`` counts, by the index of each look, the boxes it held.
    """
    if len(boxes) < CONTAINER_MIN_HELD:
        return boxes
    big_area = CONTAINER_AREA * np.median(boxes[:, 2] * boxes[:, 3])
    held = np.zeros(len(boxes), bool)
    hosts = []
    for index, other in enumerate(other_looks):
        for host in other:
            if host[4] < CONTAINER_SCORE or host[2] * host[3] < big_area:
                continue
            inside = centred_inside(boxes, host)
            if inside.sum() >= CONTAINER_MIN_HELD:
                held |= inside
                hosts.append(tuple(host))
                if used is not None:
                    used[index] = used.get(index, 0) + int(inside.sum())
    if not hosts:
        return boxes
    return np.concatenate([boxes[~held], np.array(hosts, np.float32).reshape(-1, 5)])


class SegmentationDetector:
    """The classical look as a detector: frames -> (N, 5) boxes ``x, y, w, h, score`` (vision.detect's form).

    ``hypothesis`` finds the droplets, its ``partners`` (Choice.partners)
    their outer outlines and containers, on each frame as on the frames it
    was chosen from. A batch of frames is segmented in worker processes
    (vision.detect.segment_workers), as many as the process's thread budget
    (lbtrack.resources), or here where none can be had.
    """

    batch = 8

    def __init__(self, hypothesis: Hypothesis, partners=()):
        self.hypothesis, self.partners = hypothesis, tuple(partners)

    @property
    def name(self) -> str:
        return self.hypothesis.name

    def one(self, frame) -> np.ndarray:
        grey = without_overlay(as_grey(frame))
        flat = flatten(grey)
        boxes = segment(grey, self.hypothesis, flat)
        if not self.partners:
            return boxes
        return combined(boxes, [segment(grey, p, flat) for p in self.partners], outlines=not self.hypothesis.ringed)

    def __call__(self, frames) -> list[np.ndarray]:
        import os

        from lbtrack.resources import cpu_threads

        from .segment_workers import segment_batch

        frames = list(frames)
        workers = min(len(frames), cpu_threads() or os.cpu_count() or 1)
        boxes = segment_batch(self, frames, workers) if workers > 1 else None
        return boxes if boxes is not None else [self.one(f) for f in frames]


def segmentation_scale(size_px: float) -> float:
    """The resampling (<= 1) that brings droplets of ``size_px`` down to SEGMENTATION_SIZE_PX: fewer pixels, the
    same shapes; small droplets are segmented as they come."""
    return float(np.clip(SEGMENTATION_SIZE_PX / size_px, MIN_SEGMENTATION_SCALE, 1.0)) if size_px > 0 else 1.0

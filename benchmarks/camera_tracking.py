"""Tracking on camera-look videos with exact identities: what pipelines.track gives on the kinds of issue 31.

    python -m benchmarks.camera_tracking [--frames 24] [--seeds 2] [--mixed-exposure] [--json out.json]

Each video is one of vision.detect.optics' looks set in motion, with every
object's identity known in every frame:

- the flowing looks (foam, backlit bubbles grey and binarised, packed rimmed
  droplets, droplets in a channel): one wide render seen through a window
  that slides along it by ``speed`` px a frame, as a camera sees a
  monolayer or a train of droplets flow past; objects enter and leave at
  the frame's sides. An object is in a frame where at least VISIBLE of its
  box's width is, with its box cut to the frame (a track box on a thinner
  sliver counts neither way, as the MOT benchmarks' ignore regions, nor
  does one cut by the top or bottom on an object the render did not list:
  its centre lies outside). Each frame gets
  fresh sensor noise (the grey looks), so no frame is a shifted copy of
  another;
- brightfield particles in Brownian motion on a fixed mottled background
  (optics.brightfield_particles with moved centres), re-rendered each frame.

``--mixed-exposure`` also tracks each video with 3 frames of every 6
dimmed (every grey level times DIMMED_GAIN): an auto-exposure or a lamp
that dips and comes back.

The frames go through ``pipelines.track.track_source`` as a video would
(the look and scale chosen from the first frames, the camera threshold,
DeepSORT with the droplet-aware association and the appearance embedder),
and the tracks are scored against the identities with the pipelines'
tracking metrics (MOTA, IDF1, HOTA, ID switches; IoU >= 0.5). The seconds
are pipelines.track's own (detect, embed, track), beside the frames'
pixel count.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

#: name -> (render(rng, shape), frame (H, W), object diameter px, speed px a frame); Brownian particles apart
FLOWING = {
    "foam": (lambda r, s: _optics().foam(r, s), (320, 320), 22, 4.0),
    "backlit bubbles": (
        lambda r, s: _optics().shadowgraph_bubbles(r, s, n=int(25 * s[1] / 320)),
        (320, 320),
        30,
        6.0,
    ),
    "binarised bubbles": (
        lambda r, s: _optics().shadowgraph_bubbles(r, s, n=int(25 * s[1] / 320), binarised=True),
        (320, 320),
        30,
        6.0,
    ),
    "packed droplets": (lambda r, s: _optics().packed_droplets(r, s), (320, 320), 36, 5.0),
    "channel droplets": (
        lambda r, s: _optics().channel_droplets(r, s, n=max(2, int(5 * s[1] / 480))),
        (200, 480),
        34,
        8.0,
    ),
}
PARTICLES = {"shape": (320, 320), "diameter": 20.0, "n": 5, "step": 1.5}  # Brownian: step px rms per axis a frame
IGNORE_IOU = 0.3  # a track box overlapping an ignored sliver this much is on it
VISIBLE = 0.5  # share of an object's box width in the frame for it to be there (the renders' centre rule)
NOISE = 2.0  # grey levels rms of each frame's fresh sensor noise (grey looks)


def _optics():
    from vision.detect import optics

    return optics


def flowing_video(name: str, seed: int, frames: int):
    """(frames (T, H, W) uint8, truth rows (frame, id, x, y, w, h)) of a FLOWING look sliding past."""
    render, (h, w), _, speed = FLOWING[name]
    rng = np.random.default_rng([41, seed])
    wide, boxes = render(rng, (h, w + int(np.ceil(speed * (frames - 1))) + 1))
    binary = np.isin(wide, (0, 255)).all()
    video, truth, ignored = [], [], []
    for k in range(frames):
        off = speed * k
        x0 = int(np.floor(off))
        frame = wide[:, x0 : x0 + w].astype(np.float32)
        if not binary:
            frame = frame + rng.normal(0.0, NOISE, frame.shape)
        video.append(np.clip(np.rint(frame), 0, 255).astype(np.uint8))
        # boxes in this frame's px: shifted by the whole-pixel offset and cut to the frame, kept where at
        # least VISIBLE of the object's box is in it (an object entering is there before its centre is)
        a = np.maximum(boxes[:, 0] - x0, -0.5)
        b = np.minimum(boxes[:, 0] - x0 + boxes[:, 2], w - 0.5)
        for i in np.flatnonzero(b - a >= VISIBLE * boxes[:, 2]):
            truth.append((k, i + 1, a[i], boxes[i, 1], b[i] - a[i], boxes[i, 3]))
        for i in np.flatnonzero((b - a > 0) & (b - a < VISIBLE * boxes[:, 2])):
            ignored.append((k, i + 1, a[i], boxes[i, 1], b[i] - a[i], boxes[i, 3]))
    return np.stack(video), np.array(truth, float).reshape(-1, 6), np.array(ignored, float).reshape(-1, 6)


def particle_video(seed: int, frames: int):
    """(frames, truth rows) of brightfield particles in Brownian motion on a fixed background."""
    optics = _optics()
    rng = np.random.default_rng([43, seed])
    (h, w), d = PARTICLES["shape"], PARTICLES["diameter"]
    background = optics.mottled_background(rng, (h, w))
    pad = 2 * d
    centres = optics._poisson_disc(rng, (h - 2 * pad, w - 2 * pad), d * 3)[: PARTICLES["n"]] + pad
    video, truth = [], []
    for k in range(frames):
        img, boxes = optics.brightfield_particles(rng, (h, w), d, centres=centres, background=background)
        video.append(img)
        truth += [(k, i + 1, *b) for i, b in enumerate(boxes)]
        centres = np.clip(centres + rng.normal(0.0, PARTICLES["step"], centres.shape), d, [w - d, h - d])
    return np.stack(video), np.array(truth, float), np.zeros((0, 6))


def videos(seeds, frames):
    """(name, seed, frames, truth, ignored) of every look and seed."""
    for seed in seeds:
        for name in FLOWING:
            yield (name, seed, *flowing_video(name, seed, frames))
        yield ("brightfield particles", seed, *particle_video(seed, frames))


#: --mixed-exposure: the gain of the dimmed frames (3 of every 6), an exposure that drops by 40 % and comes back
DIMMED_GAIN = 0.6


def with_dimmed(items, mixed_exposure: bool):
    """``items`` (name, seed, frames, truth, ignored), each followed (with ``mixed_exposure``) by the same video
    with every grey level of 3 frames of every 6 times DIMMED_GAIN, named "<name>, dimmed"."""
    for name, seed, video, truth, ignored in items:
        yield name, seed, video, truth, ignored
        if mixed_exposure:
            gain = np.where(np.arange(len(video)) % 6 < 3, 1.0, DIMMED_GAIN).astype(np.float32)
            dimmed = np.clip(np.round(video * gain[:, None, None]), 0, 255).astype(np.uint8)
            yield f"{name}, dimmed", seed, dimmed, truth, ignored


def without_ignored(rows: np.ndarray, ignored: np.ndarray) -> np.ndarray:
    """Track rows less those on an object the truth leaves out (a sliver at the frame's side, under VISIBLE
    of it in the frame): neither found nor invented, as the MOT benchmarks' ignore regions."""
    from vision.conventions import iou_matrix

    keep = np.ones(len(rows), bool)
    for k in np.unique(ignored[:, 0]):
        here = np.flatnonzero(rows[:, 0] == k)
        if len(here):
            keep[here] &= iou_matrix(rows[here, 2:6], ignored[ignored[:, 0] == k, 2:6]).max(axis=1) < IGNORE_IOU
    return rows[keep]


def without_unlisted_at_top_and_bottom(rows: np.ndarray, truth: np.ndarray, height: int) -> np.ndarray:
    """Track rows less those cut by the frame's top or bottom that match no object of ``truth``: the renders
    list only the objects whose centre is in the render, and one whose centre lies just past the top or
    bottom shows up to half of itself there, in no list."""
    from vision.conventions import iou_matrix

    b = rows[:, 2:6]
    cut = (b[:, 1] <= 0.0) | (b[:, 1] + b[:, 3] >= height - 1.0)
    keep = ~cut
    for j in np.flatnonzero(cut):
        here = truth[truth[:, 0] == rows[j, 0], 2:6]
        keep[j] = len(here) > 0 and iou_matrix(b[j : j + 1], here).max() >= 0.5
    return rows[keep]


def score_video(video: np.ndarray, truth: np.ndarray, ignored=None) -> dict:
    """pipelines.track's tracks of ``video`` scored against ``truth``, less the rows on ``ignored`` objects."""
    from pipelines.mot_metrics import tracking_metrics
    from pipelines.scaling import NothingDetectable
    from pipelines.sources import ArraySource
    from pipelines.track import track_source
    from pipelines.tracking_stage import rows_array

    t = time.perf_counter()
    try:
        tracked = track_source(ArraySource(video, "video"), progress=False)
    except NothingDetectable:
        return {"look": "nothing", "MOTA": None, "IDF1": None, "HOTA": None}
    wall = time.perf_counter() - t
    rows = rows_array(tracked.rows)
    if ignored is not None and len(ignored):
        rows = without_ignored(rows, ignored)
    rows = without_unlisted_at_top_and_bottom(rows, truth, video.shape[1])
    m = tracking_metrics(truth, rows[:, :6], len(video))
    return {
        "look": tracked.settings["detector"],
        **{k: round(m[k], 3) for k in ("MOTA", "IDF1", "HOTA")},
        **{k: m[k] for k in ("IDSW", "CLR_FN", "CLR_FP")},
        "true_ids": int(len(np.unique(truth[:, 1]))),
        "tracks": int(len(np.unique(rows[:, 1]))) if len(rows) else 0,
        "fps": round(len(video) / wall, 2),
        "mpx_per_s": round(video.size / wall / 1e6, 2),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.camera_tracking", description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=24, help="frames a video (default 24)")
    p.add_argument("--seeds", type=int, default=2, help="videos of each look (default 2)")
    p.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    p.add_argument("--json", help="write the rows here too")
    p.add_argument(
        "--mixed-exposure",
        action="store_true",
        help=f"also each video with every grey level times {DIMMED_GAIN} in 3 frames of every 6 (rows 'video, dimmed')",
    )
    args = p.parse_args(argv)
    rows = []
    print(f"{'video':30s} seed {'look':44s}  MOTA  IDF1  HOTA IDSW   FN   FP ids/tracks   fps")
    for name, seed, video, truth, ignored in with_dimmed(
        videos(range(args.first_seed, args.first_seed + args.seeds), args.frames), args.mixed_exposure
    ):
        r = {"video": name, "seed": seed, "frames": len(video), "frame_size": list(video.shape[1:])[::-1]}
        r |= score_video(video, truth, ignored)
        rows.append(r)
        if r["MOTA"] is None:
            print(f"{name:30s} {seed:4d} nothing detectable")
            continue
        print(
            f"{name:30s} {seed:4d} {r['look'][:44]:44s} {r['MOTA']:5.3f} {r['IDF1']:5.3f} {r['HOTA']:5.3f} "
            f"{r['IDSW']:4d} {r['CLR_FN']:4d} {r['CLR_FP']:4d} {r['true_ids']:4d}/{r['tracks']:<5d} {r['fps']:5.1f}",
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Detection on real camera images (and renders of their looks) scored against references.

    python -m benchmarks.real                      # the development sets and the rendered looks
    python -m benchmarks.real my_images/ --look auto --json out.json

Each image is read as ``pipelines.track`` reads a one-frame video: the look
(the network in its looks, or the classical segmentation) is chosen by
pipelines.scaling from that frame, then the frame is detected. A detection
matches a reference box one to one (greedy by IoU) at IoU >= 0.5; recall
and precision are summed over each set's images. "tracks": the recall of
the boxes pipelines.track writes to tracks.csv for those detections (its
tracking stage on a still video of the image): the detections' own unless
that stage changes their boxes. "IoU" and "size": the medians, over the
matched references, of the IoU of each one's best detection and of that
box's size over the reference's (sqrt of the areas' ratio): how well the
boxes hug the objects, since a droplet's size is read off its box.

The sets:

- ``../shared/data/real/<set>/`` with the references of
  ``benchmarks/real_labels/<set>/`` (benchmarks.real_reference: Hough
  circles checked and corrected by eye);
- any folder given: its images, with YOLO label files (``0 cx cy w h``,
  normalised) of the same stem in a ``labels`` folder beside it or inside it
  (the Darknet / Ultralytics layout ``images/``, ``labels/``);
- the looks of vision.detect.optics rendered with exact boxes (``--renders``
  seeds each): foam, backlit bubbles (grey and binarised), brightfield
  particles, packed rimmed droplets, droplets in a channel, bare texture;
  and the same looks at other sizes and frames (VARIED).

Speed: the seconds the chosen look takes to detect each image in a batch
of 8 copies (as the frames of a video run), as a pixel rate beside the
network's on 850x250 channel frames, also in batches of 8, in the same run.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np

from benchmarks.real_reference import LABELS, REAL
from vision.conventions import IMAGE_SUFFIXES
from vision.detect.labelled import read_yolo_boxes

VIDEO_BATCH = 8
STILL_FRAMES = 3  # a still video long enough for DeepSORT to confirm its tracks (n_init)
RENDERED = ("foam", "bubbles", "binarised bubbles", "particles", "packed droplets", "channel droplets", "texture")


def matches(truth: np.ndarray, found: np.ndarray, threshold=0.5) -> int:
    """Boxes of ``found`` matched one to one to ``truth`` at IoU >= threshold (greedy, best IoU first)."""
    from vision.conventions import matched_pairs

    return matched_pairs(truth, found, threshold)


def folder_images(folder: pathlib.Path):
    """(image path, label path) of every image of a folder with a ``labels`` folder beside or inside it."""
    labels = next((p for p in (folder / "labels", folder.parent / "labels") if p.is_dir()), None)
    if labels is None:
        raise SystemExit(f"error: {folder}: no labels folder beside it or inside it")
    for img in sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
        yield img, labels / (img.stem + ".txt")


def development_images():
    """(set, image path, label path) of the development references (benchmarks/real_labels)."""
    for label in sorted(LABELS.glob("*/*.txt")):
        images = [p for p in (REAL / label.parent.name).glob(label.stem + ".*") if p.suffix.lower() in IMAGE_SUFFIXES]
        if images:
            yield label.parent.name, images[0], label


#: the looks away from rendered()'s defaults: other sizes (12-110 px), frames (up to 800x800) and rims, as
#: other microscopes and cameras show the same kinds; rendered(), not tuned on, judge no better
VARIED = {
    "particles 12 px": lambda r, o: o.brightfield_particles(r, (500, 500), diameter=12, ring=2),
    "particles 20 px, 500x500": lambda r, o: o.brightfield_particles(r, (500, 500)),
    "particles 30 px": lambda r, o: o.brightfield_particles(r, (500, 500), diameter=30, ring=5),
    "particles 45 px": lambda r, o: o.brightfield_particles(r, (500, 500), diameter=45, ring=6, n=8),
    "foam 14 px cells": lambda r, o: o.foam(r, (400, 400), cell=14),
    "foam 40 px cells": lambda r, o: o.foam(r, (500, 500), cell=40, film=2, border=5),
    "bubbles 14 px": lambda r, o: o.shadowgraph_bubbles(r, (400, 400), diameter=14, n=60),
    "bubbles 60 px": lambda r, o: o.shadowgraph_bubbles(r, (600, 800), diameter=60, n=30),
    "binarised 20 px": lambda r, o: o.shadowgraph_bubbles(r, (600, 800), diameter=20, n=50, binarised=True),
    "binarised 50 px": lambda r, o: o.shadowgraph_bubbles(r, (600, 800), diameter=50, n=40, binarised=True),
    "packed 24 px": lambda r, o: o.packed_droplets(r, (400, 400), diameter=24, rim=2),
    "packed 60 px": lambda r, o: o.packed_droplets(r, (600, 600), diameter=60, rim=4),
    "packed 110 px": lambda r, o: o.packed_droplets(r, (800, 800), diameter=110, rim=6),
    "channel 20 px": lambda r, o: o.channel_droplets(r, (120, 480), diameter=20, n=8, rim=2),
    "channel 70 px": lambda r, o: o.channel_droplets(r, (300, 900), diameter=70, n=6, rim=5),
}


def varied(name: str, seed: int):
    """(grey image, boxes) of one of the VARIED looks."""
    from vision.detect import optics

    return VARIED[name](np.random.default_rng([77, seed]), optics)


def rendered(kind: str, seed: int):
    """(grey image, boxes) of one rendered look."""
    from vision.detect import optics

    rng = np.random.default_rng([31, seed])
    make = {
        "foam": optics.foam,
        "bubbles": optics.shadowgraph_bubbles,
        "binarised bubbles": lambda r: optics.shadowgraph_bubbles(r, binarised=True),
        "particles": optics.brightfield_particles,
        "packed droplets": optics.packed_droplets,
        "channel droplets": optics.channel_droplets,
        "texture": optics.texture,
    }[kind]
    return make(rng)


class Looks:
    """The shipped detectors (or ``weights``), made once, and the look pipelines.scaling chooses for one image."""

    def __init__(self, look: str, backend: str, weights=None, camera_weights=None):
        from pipelines.track import CAMERA_CONF, SOLVER_CONF
        from vision.detect.detector import CAMERA_WEIGHTS, DEFAULT_WEIGHTS, Detector

        self.look, self.user_weights = look, bool(weights)
        # camera images: pipelines.track's thresholds for them
        conf = {"backend": backend, "conf_threshold": CAMERA_CONF, "rescue_threshold": SOLVER_CONF}
        self.native = Detector(weights=weights or DEFAULT_WEIGHTS, **conf)
        self.camera = None if weights else Detector(weights=camera_weights or CAMERA_WEIGHTS, **conf)

    def detect(self, grey: np.ndarray, droplet_size=None) -> tuple[np.ndarray, dict, float]:
        """(detections, the look's settings (pipelines.scaling.droplet_scale; "detector": "nothing" where it
        refuses the image), seconds the look took to detect the image); ``droplet_size`` (px) as
        ``--droplet-size`` gives it, else estimated."""
        from pipelines.scaling import NothingDetectable, droplet_scale, video_detector
        from pipelines.sources import ArraySource

        source = ArraySource(grey[None], name="image")
        try:
            det, scale = droplet_scale(self.native, source, droplet_size, camera=self.camera, look=self.look)
        except NothingDetectable:
            return np.zeros((0, 5)), {"detector": "nothing", "dark_droplets": False}, 0.0
        run = video_detector(det, scale, source, self.user_weights)  # as pipelines.track detects
        found = run([grey, grey])[0]  # two frames: the segmentation's workers started, as a video's are once
        # timed as a video of this frame runs: a batch of VIDEO_BATCH frames (the segmentation's threads)
        t = time.perf_counter()
        run([grey] * VIDEO_BATCH)
        return found, scale, (time.perf_counter() - t) / VIDEO_BATCH


def still_track_boxes(grey: np.ndarray, found: np.ndarray, settings: dict) -> np.ndarray:
    """The boxes pipelines.track writes to tracks.csv for ``found`` in a still video of STILL_FRAMES copies of
    ``grey`` (its tracking stage, as for a camera video), in the last frame."""
    from pipelines.size_distribution import reads_phase_fraction
    from pipelines.sources import ArraySource
    from pipelines.tracking_stage import rows_array, track_all

    source = ArraySource(np.stack([grey] * STILL_FRAMES), name="image")
    rows, _, _ = track_all(
        source,
        [found] * STILL_FRAMES,
        progress=False,
        dark=settings["dark_droplets"],
        phase_fraction=reads_phase_fraction(settings, source),
    )
    rows = rows_array(rows)
    return rows[rows[:, 0] == STILL_FRAMES - 1, 2:6]


def network_pixel_rate(looks: Looks, frames=16) -> float:
    """Pixels a second the native network detects on 850x250 synthetic channel frames (batches of 8)."""
    from vision.detect.synthetic import emulsion_image

    imgs = [emulsion_image(np.random.default_rng([5, k]), shape=(250, 850))[0] for k in range(frames)]
    looks.native(imgs[:8])  # warm-up
    t = time.perf_counter()
    for k in range(0, frames, 8):
        looks.native(imgs[k : k + 8])
    return frames * 250 * 850 / (time.perf_counter() - t)


def box_fit(truth: np.ndarray, found: np.ndarray) -> tuple[list, list]:
    """(IoU, size ratio sqrt(w h / w_ref h_ref)) of each reference box's best detection, where IoU >= 0.5:
    how well the boxes hug the objects (a droplet's size is read off its box)."""
    from vision.conventions import iou_matrix

    if not len(truth) or not len(found):
        return [], []
    iou = iou_matrix(truth, found[:, :4])
    best, k = iou.max(axis=1), iou.argmax(axis=1)
    ok = best >= 0.5
    f, t = found[k[ok]], truth[ok]
    return best[ok].tolist(), np.sqrt(f[:, 2] * f[:, 3] / (t[:, 2] * t[:, 3])).tolist()


def score(looks: Looks, cases, sizes_given=False) -> tuple[list, dict]:
    """(per-image rows, per-set totals) of ``looks`` on (set, name, grey, truth) cases; printed as it goes.

    ``sizes_given``: each image is detected with its reference's median droplet size sqrt(w h) given
    (a user who knows the magnification), not estimated.
    """
    from vision.detect.scale import median_size

    rows, sets = [], {}
    for set_name, name, grey, truth in cases:
        size = median_size(truth) if sizes_given and len(truth) else None
        found, settings, seconds = looks.detect(grey, size)
        look, tp = settings["detector"], matches(truth, found)
        tracked = matches(truth, still_track_boxes(grey, found, settings)) if len(found) else 0
        fit = box_fit(truth, found)
        rows.append(
            {
                "set": set_name,
                "image": name,
                "look": look,
                "truth": len(truth),
                "found": len(found),
                "matched": tp,
                "tracked": tracked,
                "iou_median": round(float(np.median(fit[0])), 3) if len(fit[0]) else None,
                "size_ratio_median": round(float(np.median(fit[1])), 3) if len(fit[1]) else None,
                "seconds": round(seconds, 3),
                "pixels": int(grey.size),
            }
        )
        s = sets.setdefault(
            set_name, {"truth": 0, "found": 0, "matched": 0, "tracked": 0, "seconds": 0.0, "pixels": 0, "images": 0}
        )
        for k in ("truth", "found", "matched", "tracked", "seconds", "pixels"):
            s[k] += rows[-1][k]
        s["images"] += 1
        s.setdefault("fits", ([], []))
        s["fits"][0].extend(fit[0])
        s["fits"][1].extend(fit[1])
        print(
            f"{set_name:34s} {name[-28:]:28s} {look[:40]:40s} "
            f"truth {len(truth):4d} found {len(found):4d} matched {tp:4d} tracked {tracked:4d}"
        )
    return rows, sets


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.real", description=__doc__.split("\n\n")[0])
    p.add_argument("folders", nargs="*", type=pathlib.Path, help="folders of images with labels beside them")
    p.add_argument("--look", default="auto", choices=("auto", "network", "segmentation"))
    p.add_argument("--backend", default="onnxruntime-int8")
    p.add_argument("--weights", help="a detector of your own (lbtrack finetune) instead of the shipped ones")
    p.add_argument("--camera-weights", help="another camera-look detector beside the shipped native one")
    p.add_argument("--renders", type=int, default=2, help="rendered images of each look (default 2; 0: none)")
    p.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="the renders' first seed (default 0; others: looks the benchmark's own seeds never showed)",
    )
    p.add_argument("--json", type=pathlib.Path, help="write the table here too")
    args = p.parse_args(argv)
    from PIL import Image

    from vision.conventions import as_grey

    looks = Looks(args.look, args.backend, args.weights, args.camera_weights)
    cases = []  # (set, name, grey, truth)
    if args.folders:
        for folder in args.folders:
            for img, lab in folder_images(folder):
                grey = as_grey(np.asarray(Image.open(img)))
                cases.append((folder.name, img.name, grey, read_yolo_boxes(lab, grey.shape)))
    else:
        for name, img, lab in development_images():
            grey = as_grey(np.asarray(Image.open(img).convert("RGB")))
            cases.append((name, img.name, grey, read_yolo_boxes(lab, grey.shape)))
        seeds = range(args.first_seed, args.first_seed + args.renders)
        for kind in RENDERED:
            for seed in seeds:
                grey, truth = rendered(kind, seed)
                cases.append((f"rendered {kind}", f"seed {seed}", grey, truth))
        for name in VARIED:
            for seed in seeds:
                grey, truth = varied(name, seed)
                cases.append((f"varied {name}", f"seed {seed}", grey, truth))

    rows, sets = score(looks, cases)
    peer = network_pixel_rate(looks)
    print(f"\n{'set':34s} images truth found recall precision tracks   IoU  size  Mpx/s  x network")
    for set_name, s in sets.items():
        recall = s["matched"] / s["truth"] if s["truth"] else float("nan")
        precision = s["matched"] / s["found"] if s["found"] else (1.0 if not s["truth"] else float("nan"))
        rate = s["pixels"] / s["seconds"] if s["seconds"] else float("nan")
        tracks = s["tracked"] / s["truth"] if s["truth"] else float("nan")
        ious, sizes = s.pop("fits", ([], []))
        s["iou_median"] = round(float(np.median(ious)), 3) if ious else None
        s["size_ratio_median"] = round(float(np.median(sizes)), 3) if sizes else None
        s.update(recall=round(recall, 3), precision=round(precision, 3), track_recall=round(tracks, 3))
        s["mpx_per_s"] = round(rate / 1e6, 3)
        s["x_network"] = round(rate / peer, 2)
        print(
            f"{set_name:34s} {s['images']:6d} {s['truth']:5d} {s['found']:5d} {recall:6.3f} {precision:9.3f} "
            f"{tracks:6.3f} {s['iou_median'] or float('nan'):5.3f} {s['size_ratio_median'] or float('nan'):5.3f} "
            f"{rate / 1e6:6.2f} {rate / peer:9.2f}"
        )
    print(f"network on 850x250 channel frames: {peer / 1e6:.2f} Mpx/s ({args.backend})")
    if args.json:
        args.json.write_text(json.dumps({"sets": sets, "images": rows, "network_mpx_per_s": peer / 1e6}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

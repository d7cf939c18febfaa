"""Fine-tune the detector on a handful of a user's own labelled frames, mixed with synthetic tiles.

    lbtrack finetune LABELLED --out DIR [--iters 400] [--synthetic-share 0.5] [--valid LABELLED2]
    lbtrack track VIDEO --out RUN --weights DIR/detector.pt --look network

LABELLED is a folder of frames with labels in YOLO txt, Labelme JSON or
CVAT XML form (vision.detect.labelled: boxes, circles, ellipses or
polygons round each droplet). The frames are resampled so that their median
droplet comes to the size the detector is run at (vision.detect.scale: the
pipelines resample a video the same way), cut into random square crops,
flipped and turned, and mixed in each batch with synthetic camera-look tiles
(``--synthetic-share``, vision.detect.synthetic's camera recipe): real
frames are few, and the synthetic tiles keep what the network knows of
droplets in other looks. Training starts from the shipped camera-look
weights and follows vision.detect.training.train's schedule, with a lower
learning rate and a short burn-in.

AP@0.5 is measured before and after, on the labelled frames themselves and,
given ``--valid``, on labelled frames not trained on (the honest figure).
DIR gets ``detector.pt`` (float16 weights) with its card ``detector.json``
(data, scales, AP before and after), ``training.png``, and ``last.pt`` to
``--resume`` from.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import time

import numpy as np
import torch
from tqdm import tqdm

from lbtrack.cli_parser import CommandParser, check_folder, one_line_errors, positive_float, positive_int, share
from lbtrack.resources import machine_name

from ...conventions import yolo_labels
from ...options import torch_device
from ..detector import CAMERA_WEIGHTS, load_model
from ..labelled import Labelled, read_labelled
from ..scale import detector_scale, median_size, resample
from ..synthetic import make_image
from .train import add_schedule_options, crops_of, evaluate_ap, fit, resumed, sgd, ship

SYNTHETIC_RECIPE = "camera"


@dataclasses.dataclass
class Prepared:
    """Labelled frames at the detector's scale: images (uint8), boxes (normalised cxcywh), each frame's scale."""

    images: list
    boxes: list
    scales: list
    droplet_size_px: float


def prepare(frames: list[Labelled], size_px: float | None = None) -> Prepared:
    """Each frame resampled so that its droplets come to the detector's scale (vision.detect.scale).

    A frame's scale is that of its own labels' median size (a folder may mix magnifications), of
    ``size_px`` where given, and of all the labels' median for a frame with none labelled.
    """
    overall = median_size(np.concatenate([f.boxes for f in frames] + [np.zeros((0, 4))]))
    if not np.isfinite(overall):
        raise ValueError("no droplet is labelled in any frame: nothing to learn from")
    images, boxes, scales = [], [], []
    for f in frames:
        own = median_size(f.boxes) if size_px is None else size_px
        scale = detector_scale(own if np.isfinite(own) else overall)
        image = resample(f.image, scale)
        b = f.boxes.copy()
        b[:, :2] = (b[:, :2] + 0.5) * scale - 0.5
        b[:, 2:] *= scale
        images.append(image)
        boxes.append(yolo_labels(b, image.shape)[:, 1:])
        scales.append(scale)
    return Prepared(images, boxes, scales, overall if size_px is None else size_px)


def mixed(real, synthetic, share: float):
    """``draw(rng, n)``: each of n crops synthetic with probability ``share``, else a real one."""

    def draw(rng, n):
        n_synthetic = int(rng.binomial(n, share))
        return real(rng, n - n_synthetic) + synthetic(rng, n_synthetic)

    return draw


def synthetic_tiles(n: int, seed: int, progress=True):
    """n tiles of the camera recipe, tile k from ``default_rng([seed, 31, k])``, as (images, normalised boxes)."""
    images, boxes = [], []
    for k in tqdm(range(n), desc="synthetic tiles", disable=not progress, mininterval=1.0):
        image, b = make_image(SYNTHETIC_RECIPE, np.random.default_rng([seed, 31, k]))
        images.append(image)
        boxes.append(yolo_labels(b, image.shape)[:, 1:])
    return images, boxes


def finetune(args) -> int:
    """Run the fine-tuning the command line describes (module docstring); returns the exit status."""
    out = pathlib.Path(args.out)
    frames, kind = read_labelled(args.labelled)
    valid = read_labelled(args.valid)[0] if args.valid else []
    train = prepare(frames, args.droplet_size)
    held = prepare(valid, args.droplet_size) if valid else None
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(args.seed)
    model = load_model(args.cfg, args.init).to(args.device)
    anchors = [h.anchors for h in model.yolo_heads]
    opt = sgd(model, args.lr)

    def ap(m, prepared) -> float:
        return evaluate_ap(m, prepared.images, prepared.boxes, anchors)

    def scores(m) -> dict:
        return {"labelled": ap(m, train)} | ({"valid": ap(m, held)} if held is not None else {})

    before = scores(model)
    n_boxes = int(sum(len(b) for b in train.boxes))
    print(
        f"{len(frames)} frames ({kind}), {n_boxes} droplets, median {train.droplet_size_px:.1f} px, "
        f"resampled {min(train.scales):.3g}-{max(train.scales):.3g}x; AP@0.5 before: "
        + ", ".join(f"{k} {v:.3f}" for k, v in before.items())
    )
    start, history = 0, None
    if args.resume and (out / "last.pt").exists():
        start, history = resumed(out / "last.pt", model, opt, args.device)
    synthetic = synthetic_tiles(args.synthetic, args.seed, not args.no_progress) if args.synthetic_share else ([], [])
    draw = crops_of(train.images, train.boxes, args.input)
    if args.synthetic_share:
        draw = mixed(draw, crops_of(*synthetic, args.input), args.synthetic_share)
    t0 = time.perf_counter()
    status = fit(
        model,
        opt,
        draw,
        lambda m: ap(m, held if held is not None else train),  # the curve: the honest set where there is one
        out,
        args,
        start,
        history,
        desc="finetune",
    )
    if status:
        return status
    after = scores(model)
    card = {
        "model": "yolov3-tiny, 1 class, fine-tuned (lbtrack finetune)",
        "data": (
            f"{len(frames)} labelled frames of {args.labelled} ({kind}, {n_boxes} droplets), "
            f"{args.synthetic_share:.0%} of each batch synthetic {SYNTHETIC_RECIPE}-recipe tiles ({args.synthetic})"
        ),
        "input": f"{args.input}x{args.input} crops of the frames at the detector's scale, grey x3",
        "init": str(args.init),
        "droplet_size_px": round(train.droplet_size_px, 2),
        "scales": {f.name: s for f, s in zip(frames, train.scales)},
        "ap50_before": before,
        "ap50_after": after,
        "valid": str(args.valid) if args.valid else None,
        "wall_s": round(time.perf_counter() - t0, 1),
        "machine": machine_name(),
        "seed": args.seed,
    }
    weights = ship(out / "last.pt", out / "detector.pt", card["data"], card)
    print(
        "AP@0.5 after: "
        + ", ".join(f"{k} {v:.3f}" for k, v in after.items())
        + f"\nweights: {weights}\ntrack with: lbtrack track VIDEO --out RUN --weights {weights} --look network"
    )
    return 0


@one_line_errors
def main(argv=None) -> int:
    ap = CommandParser(
        prog="lbtrack finetune",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=__doc__.split("\n\n")[0],
        epilog="\n\n".join(__doc__.split("\n\n")[1:]),
    )
    ap.add_argument("labelled", help="folder of labelled frames (YOLO txt, Labelme JSON or CVAT XML)")
    ap.add_argument("--out", required=True, help="folder for detector.pt, its card and the training curve")
    ap.add_argument("--valid", help="folder of labelled frames not trained on, scored before and after")
    add_schedule_options(ap, iters=400, batch=8, lr=5e-4, burn_in=50, eval_every=100)
    ap.add_argument(
        "--synthetic-share",
        type=share,
        default=0.5,
        help="share of each batch drawn from synthetic camera-look tiles (default 0.5; 0: the frames alone)",
    )
    ap.add_argument("--synthetic", type=positive_int, default=400, help="synthetic tiles made (default 400)")
    ap.add_argument(
        "--droplet-size",
        type=positive_float,
        metavar="PX",
        help="droplet size the frames are scaled by (default: each frame's labels' median sqrt(w h))",
    )
    ap.add_argument("--init", default=str(CAMERA_WEIGHTS), help="weights to start from (default: camera look)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.input % 32:
        ap.error("--input must be a multiple of 32")
    check_folder(args.out)
    args.device = torch_device(args.arch)
    return finetune(args)


if __name__ == "__main__":
    raise SystemExit(main())

"""Train YOLOv3-tiny on a Darknet-layout dataset (CPU or CUDA), resumable.

    python -m vision.train --data DIR --out runs/yolo [--iters 2000] [--batch 16] [--resume]

Darknet's recipe: SGD, momentum 0.9, weight decay 5e-4 on convolution
weights only, learning rate 1e-3 with a burn-in (lr * (i/burn_in)^4) and
x0.1 steps at 80 % and 90 % of the run; the loss of ``vision.detect.training.yolo_loss``.
Gradients are clipped to norm 10. Fixed input size: the synthetic tiles are 256 x 256 at the frames' pixel
scale, so the network learns droplets at the size it meets them in
850x250 / 950x500 frames (letterboxed to 864x256 / 960x512, fully
convolutional), which multi-scale training would blur; it is also what 2
CPU cores can afford. Larger images (the paper recipe's 1040x450) are
randomly cropped to the input size, so both recipes train at the same cost.
Random flips and 90-degree turns augment.
Checkpoints (``last.pt``: model, optimiser, iteration, history) every
``--checkpoint-every`` iterations; AP@0.5 on the validation split every
``--eval-every``; ``training.png`` shows the loss with the AP curve inset.
"""

from __future__ import annotations

import itertools
import json
import pathlib
import sys
import time

import numpy as np
import torch
from tqdm import tqdm

from lbtrack.cli_parser import CommandParser, one_line_errors, positive_float, positive_int

from ...conventions import DARKNET_SHIFT, from_yolo_labels, pad_to_multiple
from ...options import add_arch_option, torch_device
from ...weights import WeightsError, load_torch_file
from ..average_precision import average_precision
from ..dataset import read_split
from ..decode import postprocess, to_input
from ..detector import DEFAULT_CFG, load_model
from ..yolo_model import DarknetModel
from .yolo_loss import yolo_loss


def _augment(img, boxes, rng):
    b = boxes.copy()
    if rng.random() < 0.5:
        img = img[:, ::-1]
        b[:, 0] = 1 - b[:, 0]
    if rng.random() < 0.5:
        img = img[::-1, :]
        b[:, 1] = 1 - b[:, 1]
    if img.shape[0] == img.shape[1] and rng.random() < 0.5:
        img = img.T
        b = b[:, [1, 0, 3, 2]]
    return np.ascontiguousarray(img), b


def random_crop(img, boxes, size, rng, keep=0.4):
    """A random ``size`` x ``size`` window of a larger image; boxes (normalised cxcywh) clipped to it.

    A droplet cut by the window stays labelled (its clipped box) while at least
    ``keep`` of its box area is inside, as Darknet's jitter crops do.
    """
    h, w = img.shape
    if (h, w) == (size, size):
        return img, boxes
    y0, x0 = rng.integers(0, max(h - size, 0) + 1), rng.integers(0, max(w - size, 0) + 1)
    b = np.asarray(boxes, float).reshape(-1, 4) * [w, h, w, h]
    xa, ya = np.clip(b[:, 0] - b[:, 2] / 2 - x0, 0, size), np.clip(b[:, 1] - b[:, 3] / 2 - y0, 0, size)
    xb, yb = np.clip(b[:, 0] + b[:, 2] / 2 - x0, 0, size), np.clip(b[:, 1] + b[:, 3] / 2 - y0, 0, size)
    ok = ((xb - xa) * (yb - ya) >= keep * b[:, 2] * b[:, 3]) & (xb - xa > 2) & (yb - ya > 2)
    out = np.stack([(xa + xb) / 2, (ya + yb) / 2, xb - xa, yb - ya], 1)[ok] / size
    return pad_to_multiple(img[y0 : y0 + size, x0 : x0 + size], size), out


def evaluate_ap(model, images, boxes, anchors_per_head, batch=16, conf=0.005):
    """AP@0.5 of ``model`` on uint8 images (any sizes) with normalised cxcywh boxes.

    Images are padded right/bottom to multiples of 32 (boxes keep their pixel positions).
    """
    model.eval()
    dets = [None] * len(images)
    # batches of one image size (a solver-made dataset holds frames of several sizes)
    order = sorted(range(len(images)), key=lambda k: images[k].shape)
    with torch.inference_mode():
        for _, group in itertools.groupby(order, key=lambda k: images[k].shape):
            group = list(group)
            for k in range(0, len(group), batch):
                idx = group[k : k + batch]
                imgs = pad_to_multiple(np.stack([images[i] for i in idx]))
                h, w = imgs.shape[1:]
                for i, d in zip(idx, postprocess(model(to_input(imgs)), anchors_per_head, (w, h), conf, 0.45)):
                    d[:, :2] -= DARKNET_SHIFT
                    dets[i] = d
    truths = [from_yolo_labels(b, img.shape) for b, img in zip(boxes, images)]
    return average_precision(dets, truths)


def plot_history(history, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    it = [h["iter"] for h in history["loss"]]
    fig, ax = plt.subplots(figsize=(6, 4))
    loss = np.array([h["loss"] for h in history["loss"]])
    ax.plot(it, loss, lw=0.5, alpha=0.4, label="loss")
    if len(loss) >= 50:  # running mean over 50 iterations
        ax.plot(it[49:], np.convolve(loss, np.ones(50) / 50, mode="valid"), lw=1.2, label="mean of 50")
        ax.legend(loc="lower left", fontsize=7)
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss")
    ax.set_yscale("log")
    if history["ap"]:
        ins = ax.inset_axes([0.5, 0.5, 0.45, 0.4])
        ins.plot([h["iter"] for h in history["ap"]], [h["ap50"] for h in history["ap"]], "o-", ms=3)
        ins.set_title("AP@0.5 (validation)", fontsize=8)
        ins.set_ylim(0, 1)
        ins.set_xlim(0, max(it))
        ins.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ship(checkpoint, out, data_desc: str, extra: dict | None = None) -> pathlib.Path:
    """Write a checkpoint's model as float16 weights ``out`` (.pt) plus a model card (.json)."""
    state = load_torch_file(checkpoint)
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({k: v.half() if v.is_floating_point() else v for k, v in state["model"].items()}, out)
    hist = state["history"]
    card = {
        "model": "yolov3-tiny, 1 class (vision/models/yolov3-tiny-droplet.cfg)",
        "data": data_desc,
        "iterations": state["iter"],
        "input": "256x256 synthetic tiles at the frames' pixel scale, grey x3",
        "wall_s": round(hist["ap"][-1]["wall_s"], 1) if hist["ap"] else None,
        "ap50_validation": hist["ap"][-1]["ap50"] if hist["ap"] else None,
        "ap50_curve": hist["ap"],
        "machine": "2-core x86_64 CPU (the development machine)",
        **(extra or {}),
    }
    out.with_suffix(".json").write_text(json.dumps(card, indent=1) + "\n")
    return out


def add_schedule_options(ap, *, iters: int, batch: int, lr: float, burn_in: int, eval_every: int) -> None:
    """The training schedule's options (fit's ``args``), with a command's defaults; also --cfg, --seed,
    --resume, --arch."""
    ap.add_argument("--cfg", default=str(DEFAULT_CFG))
    ap.add_argument("--iters", type=positive_int, default=iters, help=f"training iterations (default {iters})")
    ap.add_argument("--batch", type=positive_int, default=batch, help=f"images a batch (default {batch})")
    ap.add_argument("--lr", type=positive_float, default=lr, help=f"learning rate (default {lr:g})")
    ap.add_argument("--burn-in", type=positive_int, default=burn_in, help=f"warm-up iterations (default {burn_in})")
    ap.add_argument("--eval-every", type=positive_int, default=eval_every)
    ap.add_argument("--checkpoint-every", type=positive_int, default=50)
    ap.add_argument(
        "--input",
        type=positive_int,
        default=256,
        help="square training input (px, multiple of 32); larger images are randomly cropped to it",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    add_arch_option(ap)


@one_line_errors
def main(argv=None):
    ap = CommandParser(prog="python -m vision.train", description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="Darknet-layout dataset folder (python -m vision.dataset)")
    ap.add_argument("--out", default="runs/yolo")
    add_schedule_options(ap, iters=2000, batch=16, lr=1e-3, burn_in=200, eval_every=200)
    ap.add_argument("--init", help="start from these weights (.pt or Darknet .weights) instead of random: fine-tuning")
    args = ap.parse_args(argv)
    args.device = torch_device(args.arch)
    if args.input % 32:
        ap.error("--input must be a multiple of 32")
    try:
        return _train(args)
    except (ValueError, OSError, FloatingPointError) as exc:  # bad data, weights or checkpoint: one line
        print(f"error: {exc}", file=sys.stderr)
        return 2


def sgd(model, lr: float) -> torch.optim.SGD:
    """Darknet's optimiser: SGD, momentum 0.9, weight decay 5e-4 on convolution weights only."""
    decay, no_decay = [], []
    for m in model.modules():
        if isinstance(m, torch.nn.Conv2d):
            decay.append(m.weight)
            if m.bias is not None:
                no_decay.append(m.bias)
        elif isinstance(m, torch.nn.BatchNorm2d):
            no_decay += [m.weight, m.bias]
    return torch.optim.SGD(
        [{"params": decay, "weight_decay": 5e-4}, {"params": no_decay, "weight_decay": 0.0}], lr=lr, momentum=0.9
    )


def crops_of(images, boxes, size):
    """``draw(rng, n)``: n random ``size`` crops of the images, flipped and turned at random."""

    def draw(rng, n):
        idx = rng.integers(0, len(images), n)
        return [_augment(*random_crop(images[k], boxes[k], size, rng), rng) for k in idx]

    return draw


def resumed(checkpoint: pathlib.Path, model, opt, device) -> tuple[int, dict]:
    """(iteration, history) of a training checkpoint, loaded into ``model`` and ``opt``."""
    state = load_torch_file(checkpoint, map_location=device)
    try:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["opt"])
        return state["iter"], state["history"]
    except (KeyError, TypeError, RuntimeError, ValueError):
        raise WeightsError(f"{checkpoint}: not a training checkpoint of this cfg (model, opt, iter, history)") from None


def fit(model, opt, draw, evaluate, out, args, start=0, history=None, desc="yolo") -> int:
    """Train ``model`` from iteration ``start`` to ``args.iters`` on batches ``draw(rng, args.batch)`` gives.

    ``draw`` returns (uint8 image, normalised cxcywh boxes) pairs of ``args.input`` px squares;
    ``evaluate(model)`` gives AP@0.5 every ``args.eval_every`` iterations. Darknet's schedule
    (module docstring); ``out/last.pt`` checkpoints, ``training.png`` and ``history.json``.
    Returns 0, or 130 when interrupted (the checkpoint then holds the last iteration).
    """
    history = history or {"loss": [], "ap": []}
    heads = model.yolo_heads
    anchors, masks = heads[0].all_anchors, [h.mask for h in heads]
    rng = np.random.default_rng([args.seed, start])
    net_wh = (args.input, args.input)
    t0 = time.perf_counter()
    bar = tqdm(range(start, args.iters), initial=start, total=args.iters, desc=desc, mininterval=2.0)

    def save(i):
        torch.save(
            {"model": model.state_dict(), "opt": opt.state_dict(), "iter": i, "history": history, "cfg": args.cfg},
            out / "last.pt",
        )
        plot_history(history, out / "training.png")
        (out / "history.json").write_text(json.dumps(history))

    i = start
    try:
        for i in bar:
            lr = args.lr * min(1.0, ((i + 1) / args.burn_in) ** 4)
            if i >= 0.8 * args.iters:
                lr *= 0.1
            if i >= 0.9 * args.iters:
                lr *= 0.1
            for g in opt.param_groups:
                g["lr"] = lr
            pairs = draw(rng, args.batch)
            x = to_input(np.stack([p[0] for p in pairs])).to(args.device)
            model.train()
            loss, parts = yolo_loss(model(x), [p[1] for p in pairs], anchors, masks, net_wh)
            opt.zero_grad()
            loss.backward()
            if not torch.isfinite(loss):
                raise FloatingPointError(f"loss is {float(loss)} at iteration {i}: lower --lr")
            # from scratch the first iterations see huge objectness gradients; clipping keeps
            # SGD on track through the burn-in
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            history["loss"].append({"iter": i + 1, "loss": loss.item(), **parts})
            bar.set_postfix(loss=f"{history['loss'][-1]['loss']:.2f}", lr=f"{lr:.1e}")
            if (i + 1) % args.eval_every == 0 or i + 1 == args.iters:
                ap50 = evaluate(model)
                history["ap"].append({"iter": i + 1, "ap50": ap50, "wall_s": time.perf_counter() - t0})
                tqdm.write(f"iter {i + 1}: AP@0.5 = {ap50:.4f}")
            if (i + 1) % args.checkpoint_every == 0 or i + 1 == args.iters:
                save(i + 1)
    except KeyboardInterrupt:
        save(i)
        print(f"interrupted at iteration {i}; continue with --resume")
        return 130
    return 0


def _train(args) -> int:
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(args.seed)
    if args.init:
        model = load_model(args.cfg, args.init).to(args.device)
    else:
        model = DarknetModel(args.cfg).to(args.device)
    anchors_per_head = [h.anchors for h in model.yolo_heads]
    opt = sgd(model, args.lr)
    images, boxes = read_split(args.data, "train")
    v_images, v_boxes = read_split(args.data, "valid")
    start, history = 0, None
    if args.resume and (out / "last.pt").exists():
        start, history = resumed(out / "last.pt", model, opt, args.device)
    return fit(
        model,
        opt,
        crops_of(images, boxes, args.input),
        lambda m: evaluate_ap(m, v_images, v_boxes, anchors_per_head),
        out,
        args,
        start,
        history,
    )


if __name__ == "__main__":
    raise SystemExit(main())

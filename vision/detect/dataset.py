"""Write a synthetic Darknet dataset: images/, labels/, train.txt, valid.txt, obj.names, obj.data.

    python -m vision.dataset --out data_synth --n 3000 [--recipe emulsion|paper] [--seed 0]

Image k is generated from ``numpy.random.default_rng([seed, k])``, so any
image can be regenerated alone. 5 % of the images (every 20th) are held out
for validation, as in the paper. The layout is Darknet's, so the same data
trains with Darknet itself (``darknet detector train obj.data cfg``).
"""

from __future__ import annotations

import pathlib

import numpy as np
from PIL import Image
from tqdm import tqdm

from lbtrack.cli_parser import CommandParser, check_folder, one_line_errors, positive_int

from ..conventions import yolo_labels
from .synthetic import RECIPES, make_image


def write_dataset(out, n, recipe="emulsion", seed=0, progress=True):
    """n synthetic images of ``recipe``, image k from ``default_rng([seed, k])``, into ``out``."""
    items = (make_image(recipe, np.random.default_rng([seed, k])) for k in range(n))
    return write_images(out, tqdm(items, total=n, desc=f"dataset ({recipe})", disable=not progress, mininterval=1.0))


def write_images(out, items):
    """Darknet layout in ``out`` from (uint8 image, (N, 4) px boxes) pairs; every 20th held out."""
    out = pathlib.Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "labels").mkdir(exist_ok=True)
    train, valid = [], []
    for k, (img, boxes) in enumerate(items):
        name = f"{k:06d}"
        Image.fromarray(img).save(out / "images" / f"{name}.png")
        rows = yolo_labels(boxes, img.shape)
        np.savetxt(out / "labels" / f"{name}.txt", rows, fmt=["%d", "%.6f", "%.6f", "%.6f", "%.6f"])
        (valid if k % 20 == 19 else train).append(str((out / "images" / f"{name}.png").resolve()))
    (out / "train.txt").write_text("\n".join(train) + "\n")
    (out / "valid.txt").write_text("\n".join(valid) + "\n")
    (out / "obj.names").write_text("droplet\n")
    (out / "obj.data").write_text(
        f"classes = 1\ntrain = {out.resolve()}/train.txt\nvalid = {out.resolve()}/valid.txt\n"
        f"names = {out.resolve()}/obj.names\nbackup = {out.resolve()}/backup\n"
    )
    return out


def read_split(data_dir, split="train"):
    """(images uint8 list, boxes list of (n, 4) normalised cxcywh) of a Darknet-layout split."""
    data_dir = pathlib.Path(data_dir)
    listing = data_dir / f"{split}.txt"
    if not listing.exists():
        raise ValueError(f"{data_dir}: no {split}.txt (not a Darknet-layout dataset)")
    images, boxes = [], []
    for line in listing.read_text().split():
        p = pathlib.Path(line)
        images.append(np.asarray(Image.open(p).convert("L")))
        lab = p.parent.parent / "labels" / (p.stem + ".txt")
        rows = np.loadtxt(lab, ndmin=2) if lab.exists() and lab.stat().st_size else np.zeros((0, 5))
        boxes.append(rows[:, 1:5].reshape(-1, 4))
    return images, boxes


@one_line_errors
def main(argv=None):
    ap = CommandParser(prog="python -m vision.dataset", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--n", type=positive_int, default=3000)
    ap.add_argument("--recipe", default="emulsion", choices=RECIPES)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    write_dataset(check_folder(a.out), a.n, a.recipe, a.seed)


if __name__ == "__main__":
    main()

"""What fine-tuning on 5 labelled real frames gains, scored on real frames not trained on.

    python -m benchmarks.finetune [--iters 400] [--work DIR] [--json out.json]

The development references (benchmarks/real_labels) are split into the
five frames a user would label (``TRAIN``: one of each kind the set holds,
a dense channel, a packed monolayer, a junction, dyed droplets in a taper,
a large droplet with beads) and the frames held out (every other referenced
frame, the empty channel included). ``lbtrack finetune`` trains on the five
as YOLO files (with ``--valid`` on the held-out ones for its AP curve),
then each detector is scored on the held-out frames as benchmarks.real
scores a set (look chosen by pipelines.scaling, one-to-one matches at IoU
>= 0.5), with the droplet size estimated from the frame and given (each
frame's reference median, as ``--droplet-size`` gives it):

- the shipped detectors, look chosen (the network's looks or the classical segmentation);
- the shipped camera-look network alone;
- the fine-tuned network alone;
- the fine-tuned network with the segmentation as its second opinion (look chosen).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import tempfile

from benchmarks.real import Looks, development_images, score

#: the frames a user labels: (set, image stem)
TRAIN = (
    ("microfluidic_scenes", "droplets"),
    ("microfluidic_scenes", "snapshot_00"),
    ("microfluidic_scenes", "snapshot_10"),
    ("microfluidic_scenes", "snapshot_58"),
    ("reinjected_droplet", "20170616_Reinjection_at_00h02min0000000000"),
)


def yolo_folders(work: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """(train, held-out) folders in the YOLO layout images/ + labels/, from the development references."""
    folders = {"train": work / "train", "held_out": work / "held_out"}
    for folder in folders.values():
        shutil.rmtree(folder, ignore_errors=True)
        (folder / "images").mkdir(parents=True)
        (folder / "labels").mkdir()
    for set_name, image, label in development_images():
        folder = folders["train" if (set_name, image.stem) in TRAIN else "held_out"]
        (folder / "images" / image.name).symlink_to(image.resolve())
        shutil.copy(label, folder / "labels" / label.name)
    return folders["train"], folders["held_out"]


def cases_of(folder: pathlib.Path) -> list:
    """(set, name, grey, truth boxes) of a YOLO folder's frames, as benchmarks.real.score takes them."""
    from vision.detect.labelled import read_labelled

    frames, _ = read_labelled(folder)
    return [("held out", f.name, f.image, f.boxes) for f in frames]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.finetune", description=__doc__.split("\n\n")[0])
    p.add_argument("--iters", type=int, default=400)
    p.add_argument("--work", type=pathlib.Path, help="folder for the data and the fine-tuned model (default: temp)")
    p.add_argument("--backend", default="onnxruntime-int8")
    p.add_argument("--json", type=pathlib.Path)
    p.add_argument("--reuse", action="store_true", help="score the model already in --work, do not train again")
    args = p.parse_args(argv)
    from vision.detect.detector import CAMERA_WEIGHTS
    from vision.detect.training import finetune

    work = args.work or pathlib.Path(tempfile.mkdtemp(prefix="lbtrack-finetune-"))
    train, held_out = yolo_folders(work)
    model = work / "model"
    if not (args.reuse and (model / "detector.pt").exists()):
        status = finetune.main([str(train), "--valid", str(held_out), "--out", str(model), "--iters", str(args.iters)])
        if status:
            return status
    weights = model / "detector.pt"
    cases = cases_of(held_out)
    detectors = {
        "shipped, look chosen": Looks("auto", args.backend),
        "shipped camera network": Looks("network", args.backend, CAMERA_WEIGHTS),
        "fine-tuned network": Looks("network", args.backend, weights),
        "fine-tuned, look chosen": Looks("auto", args.backend, weights),
    }
    result = {"train": [stem for _, stem in TRAIN], "iters": args.iters, "card": str(weights.with_suffix(".json"))}
    for sizes in ("estimated", "given"):
        for name, looks in detectors.items():
            key = f"{name}, sizes {sizes}"
            print(f"\n{key}")
            rows, sets = score(looks, cases, sizes_given=sizes == "given")
            s = sets["held out"]
            recall = s["matched"] / s["truth"]
            precision = s["matched"] / s["found"] if s["found"] else float("nan")
            result[key] = {"recall": round(recall, 3), "precision": round(precision, 3), "images": rows}
    for key, r in result.items():
        if isinstance(r, dict) and "recall" in r:
            print(f"{key:45s} recall {r['recall']:.3f} precision {r['precision']:.3f}")
    card = json.loads(weights.with_suffix(".json").read_text())
    result["ap50_before"], result["ap50_after"] = card["ap50_before"], card["ap50_after"]
    if args.json:
        args.json.write_text(json.dumps(result, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

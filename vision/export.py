"""Export the detector: ``python -m vision.export --format darknet|onnx --out DIR``.

Darknet: a ``.cfg`` + ``.weights`` pair Darknet (and OpenCV 4's readNetFromDarknet) loads.
ONNX: opset 17, input ``images`` (B, 3, H, W) float in [0, 1], dynamic batch and size,
one output per [yolo] head (raw, as the PyTorch model returns them).
"""
from __future__ import annotations

import argparse
import pathlib
import shutil
import sys

import torch


def export_onnx(model, path):
    """Write ``model`` as ONNX (opset 17, dynamic batch and size) to ``path``, a path or a binary file object."""
    import warnings

    target = path
    if not hasattr(path, "write"):
        path = pathlib.Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        target = str(path)
    x = torch.zeros(1, 3, model.height, model.width)
    names = [f"head{k}" for k in range(sum(1 for k in model.kinds if k == "yolo"))]
    dyn = {"images": {0: "batch", 2: "height", 3: "width"}}
    dyn.update({n: {0: "batch", 2: f"h{n}", 3: f"w{n}"} for n in names})
    with warnings.catch_warnings():  # the exporter's notes on constant folding of Slice are harmless
        warnings.simplefilter("ignore")
        torch.onnx.export(model.eval(), (x,), target, input_names=["images"], output_names=names,
                          dynamic_axes=dyn, opset_version=17, dynamo=False)
    return path


def main(argv=None):
    from .darknet_weights import WeightsError, save_darknet_weights
    from .detector import DEFAULT_CFG, DEFAULT_WEIGHTS, load_model

    ap = argparse.ArgumentParser(prog="python -m vision.export", description=__doc__.split("\n\n")[0])
    ap.add_argument("--format", required=True, choices=("darknet", "onnx"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--cfg", default=str(DEFAULT_CFG))
    ap.add_argument("--weights", default=str(DEFAULT_WEIGHTS))
    a = ap.parse_args(argv)
    try:
        model = load_model(a.cfg, a.weights)
    except (WeightsError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.format == "darknet":
        shutil.copy(a.cfg, out / "yolov3-tiny-droplet.cfg")
        save_darknet_weights(model, out / "yolov3-tiny-droplet.weights")
        print(f"wrote {out / 'yolov3-tiny-droplet.cfg'} and {out / 'yolov3-tiny-droplet.weights'}")
    else:
        print(f"wrote {export_onnx(model, out / 'yolov3-tiny-droplet.onnx')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

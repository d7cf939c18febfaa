"""The detector as an ONNX graph: opset 17, input ``images`` (B, 3, H, W) float in [0, 1],
dynamic batch and size, one raw output per [yolo] head (as the PyTorch model returns them).
"""

from __future__ import annotations

import pathlib
import warnings

import torch


def export_onnx(model, path):
    """Write ``model`` as ONNX (opset 17, dynamic batch and size) to ``path``, a path or a binary file object."""
    target = path
    if not hasattr(path, "write"):
        path = pathlib.Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        target = str(path)
    x = torch.zeros(1, 3, model.height, model.width)
    names = [f"head{k}" for k in range(len(model.yolo_heads))]
    dyn = {"images": {0: "batch", 2: "height", 3: "width"}}
    dyn.update({n: {0: "batch", 2: f"h{n}", 3: f"w{n}"} for n in names})
    with warnings.catch_warnings():  # the exporter's notes on constant folding of Slice are harmless
        warnings.simplefilter("ignore")
        torch.onnx.export(
            model.eval(),
            (x,),
            target,
            input_names=["images"],
            output_names=names,
            dynamic_axes=dyn,
            opset_version=17,
            dynamo=False,
        )
    return path

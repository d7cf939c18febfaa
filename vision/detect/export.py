"""Export the detector: ``python -m vision.export --format darknet|onnx --out DIR``.

Darknet: a ``.cfg`` + ``.weights`` pair Darknet (and OpenCV 4's readNetFromDarknet) loads.
ONNX: the graph of ``vision.detect.onnx_export`` (opset 17, dynamic batch and size, raw heads).
"""

from __future__ import annotations

import shutil

from lbtrack.cli_parser import CommandParser, check_folder, one_line_errors

from .darknet_weights import save_darknet_weights
from .detector import DEFAULT_CFG, DEFAULT_WEIGHTS, load_model
from .onnx_export import export_onnx


@one_line_errors
def main(argv=None):
    ap = CommandParser(prog="python -m vision.export", description=__doc__.split("\n\n")[0])
    ap.add_argument("--format", required=True, choices=("darknet", "onnx"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--cfg", default=str(DEFAULT_CFG))
    ap.add_argument("--weights", default=str(DEFAULT_WEIGHTS))
    a = ap.parse_args(argv)
    out = check_folder(a.out)
    model = load_model(a.cfg, a.weights)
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

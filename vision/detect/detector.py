"""Droplet detector: YOLOv3-tiny inference on frames of any size, torch or ONNX Runtime.

Frames are padded (right and bottom, edge pixels repeated, no rescaling: the
network was trained at the frames' pixel scale) to a multiple of 32, run
through the network in batches, decoded, thresholded and NMS-ed; boxes come
back in frame pixels as (x, y, w, h, score) in ``vision.conventions``' box
convention (a box around columns i..j has x = i - 0.5, w = j - i + 1).
"""

from __future__ import annotations

import io
import pathlib

import numpy as np
import torch

from lbtrack.resources import cpu_threads

from ..conventions import DARKNET_SHIFT, as_grey, clipped_to_frame, nms, pad_to_multiple
from ..models import model_file
from ..options import BACKENDS
from ..weights import WeightsError, load_torch_file, state_dict_of
from .darknet_weights import load_darknet_weights
from .decode import decode, to_input
from .yolo_model import DarknetModel

DEFAULT_CFG = model_file("yolov3-tiny-droplet.cfg")
DEFAULT_WEIGHTS = model_file("yolov3-tiny-droplet.pt")
#: the detector fine-tuned on camera looks (polarity, rims, contrast, ...: vision.detect.appearance);
#: pipelines.track picks it over DEFAULT_WEIGHTS where it finds the droplets better (pipelines.scaling)
CAMERA_WEIGHTS = model_file("yolov3-tiny-camera.pt")
#: the detector trained on the paper's recipe, for the pipelines' ablation
PAPER_WEIGHTS = model_file("yolov3-tiny-paper.pt")
#: a box under the confidence threshold is kept (``rescue_threshold``) where it is sized like the frame's sure
#: boxes, within this factor of their median, and there are this many of those to say what size that is
RESCUE_SIZE = 1.3
RESCUE_MIN_SURE = 3


def size_consistent(boxes: np.ndarray, conf: float, shape) -> np.ndarray:
    """``boxes`` (x, y, w, h, score) at or over ``conf``, and those under it sized like them, in a frame of
    ``shape`` (H, W).

    Droplets of one emulsion are alike: where a dense train presses them
    together (a camera's chain of touching droplets), the network is less
    sure of each, but they stay the size of the others. What else it boxes
    less surely differs in size (the plugs between droplets in a channel,
    1.5-1.6x; a packed monolayer's interstices, 0.2x; dust specks) or lies
    at the frame's edge, where a box shows only what the frame cuts, whose
    size says nothing (the continuous phase between the last droplet and
    the edge).
    """
    sure = boxes[:, 4] >= conf
    if sure.sum() < RESCUE_MIN_SURE:
        return boxes[sure]
    size = np.sqrt(boxes[:, 2] * boxes[:, 3])
    alike = np.abs(np.log(np.maximum(size, 1e-3) / max(np.median(size[sure]), 1e-3))) <= np.log(RESCUE_SIZE)
    h, w = shape
    whole = (boxes[:, 0] > 0) & (boxes[:, 1] > 0)
    whole &= (boxes[:, 0] + boxes[:, 2] < w - 1) & (boxes[:, 1] + boxes[:, 3] < h - 1)
    return boxes[sure | (alike & whole)]


def load_model(cfg=DEFAULT_CFG, weights=DEFAULT_WEIGHTS) -> DarknetModel:
    """Build from the cfg and load a PyTorch state dict (.pt, float16 or 32) or Darknet .weights."""
    model = DarknetModel(cfg)
    weights = pathlib.Path(weights)
    if not weights.exists():
        raise WeightsError(f"{weights}: weights file not found")
    if weights.suffix == ".weights":
        load_darknet_weights(model, weights)
    else:
        state = state_dict_of(load_torch_file(weights), weights, "YOLOv3-tiny detector")
        try:
            model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
        except RuntimeError:
            raise WeightsError(f"{weights}: weights do not match the cfg {pathlib.Path(cfg).name}") from None
    return model.eval()


class Detector:
    """``Detector()(frames)`` -> list of (N, 5) arrays (x, y, w, h, score) in frame pixels.

    Parameters
    ----------
    cfg, weights : paths
        Darknet cfg and weights (.pt state dict or Darknet .weights).
    backend : {"torch", "onnxruntime", "onnxruntime-int8"}
        onnxruntime-int8 runs the statically quantized network (vision.detect.quantize).
    device : "cpu" or "cuda" (torch; onnxruntime uses CUDA if its CUDA provider is installed)
    conf_threshold, nms_threshold : float
    rescue_threshold : float or None
        Boxes from this confidence up to ``conf_threshold`` are kept where they are sized like the frame's
        boxes over it (:func:`size_consistent`); None: none.
    batch : int
        Frames per forward pass.
    """

    def __init__(
        self,
        cfg=DEFAULT_CFG,
        weights=DEFAULT_WEIGHTS,
        backend="torch",
        device="cpu",
        conf_threshold=0.25,
        nms_threshold=0.45,
        batch=8,
        rescue_threshold=None,
    ):
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
        self.model = load_model(cfg, weights).to(device)
        self.anchors = [head.anchors for head in self.model.yolo_heads]
        self.backend, self.device = backend, device
        self.conf, self.iou, self.batch = conf_threshold, nms_threshold, batch
        self.rescue = conf_threshold if rescue_threshold is None else min(rescue_threshold, conf_threshold)
        self._ort = None
        if backend.startswith("onnxruntime"):
            import onnxruntime as ort

            from .onnx_export import export_onnx

            if backend == "onnxruntime-int8":
                from .quantize import quantized_onnx

                onnx_bytes = quantized_onnx(self.model)
            else:
                buf = io.BytesIO()  # exported in memory: nothing cached on disk that could go stale
                export_onnx(self.model, buf)
                onnx_bytes = buf.getvalue()
            providers = [
                p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in ort.get_available_providers()
            ]
            options = ort.SessionOptions()
            threads = cpu_threads()
            if threads:  # a sweep's point: its share of the cores, not all of them
                options.intra_op_num_threads = threads
                options.inter_op_num_threads = 1
            self._ort = ort.InferenceSession(onnx_bytes, sess_options=options, providers=providers)

    def _heads(self, x: np.ndarray):
        if self._ort is not None:
            outs = self._ort.run(None, {"images": x})
            return [torch.from_numpy(o) for o in outs]
        with torch.inference_mode():
            return [h.float().cpu() for h in self.model(torch.from_numpy(x).to(self.device))]

    def __call__(self, frames) -> list[np.ndarray]:
        single = isinstance(frames, np.ndarray) and frames.ndim == 2
        seq = [frames] if single else list(frames)
        grey = [as_grey(f) for f in seq]
        if len({g.shape for g in grey}) > 1:
            raise ValueError("all frames of one call must have the same size")
        results = []
        for k in range(0, len(grey), self.batch):
            chunk = pad_to_multiple(np.stack(grey[k : k + self.batch]))
            x = to_input(chunk).numpy()
            h, w = chunk.shape[1:]
            for d in decode(self._heads(x), self.anchors, (w, h)):
                d = d[d[:, 4] >= self.rescue]
                d[:, :2] -= DARKNET_SHIFT  # the network's boxes are in Darknet's pixel convention
                d = clipped_to_frame(nms(d, self.iou), grey[0].shape)
                results.append(size_consistent(d, self.conf, grey[0].shape) if self.rescue < self.conf else d)
        return results[0:1] if single else results

"""Int8 ONNX model of the detector (static quantization, QDQ), for CPUs with VNNI/AMX int8 units.

Weights are quantized per output channel, activations per tensor (uint8)
with ranges calibrated on synthetic emulsion tiles (fixed seeds), so the
result depends only on the float model; the two YOLO head convolutions stay
float.

The weights use 7 of their 8 bits (``reduce_range``: [-64, 63]) so that the
result is the same on every x86 CPU by construction. Without VNNI (AVX2-only
machines) ONNX Runtime multiplies uint8 activations by int8 weights with
VPMADDUBSW, which adds each pair of products into a saturating int16 lane:
255 * 127 * 2 = 64770 overflows 32767, and the detector then misses boxes
the float model finds. With 7-bit weights a pair is at most 255 * 64 * 2 =
32640, which fits; VNNI's VPDPBUSD (32-bit sums) gives the same integers.
``BENCHMARKS.md`` has the measured speeds and the AP@0.5 it costs.

The quantized model is cached under ``~/.cache/lbtrack`` keyed by a hash of
the float model's ONNX bytes and the quantization recipe, so a change of
weights, cfg or recipe never reuses a stale file; quantizing takes a few
seconds.
"""

from __future__ import annotations

import hashlib
import io
import pathlib
import tempfile

import numpy as np

CALIBRATION_TILES = 48
# part of the cache key: a change of the quantization recipe never reuses an old file
RECIPE = "qdq-u8s7-per-channel-float-heads"
CACHE = pathlib.Path.home() / ".cache" / "lbtrack"


def _calibration_reader(n=CALIBRATION_TILES):
    from onnxruntime.quantization import CalibrationDataReader

    from .decode import to_input
    from .synthetic import make_image

    class Tiles(CalibrationDataReader):
        def __init__(self):
            self.it = (
                to_input(make_image("emulsion", np.random.default_rng([7, k]))[0][None]).numpy() for k in range(n)
            )

        def get_next(self):
            x = next(self.it, None)
            return None if x is None else {"images": x}

    return Tiles()


def _head_convs(path) -> list[str]:
    """Names of the convolutions that produce the network's outputs (the YOLO heads).

    They stay float: quantized to uint8 their outputs (t_x, t_y, t_w, t_h) move
    in steps, which snaps every box to a few widths (w = anchor * exp(t_w))
    and costs localization; they are 1x1 convolutions with 18 filters, a few
    per cent of the network's work.
    """
    import onnx

    graph = onnx.load(str(path)).graph
    outputs = {o.name for o in graph.output}
    return [n.name for n in graph.node if set(n.output) & outputs]


def quantized_onnx(model) -> bytes:
    """Bytes of the int8 QDQ ONNX model of ``model`` (a DarknetModel), from the cache when possible."""
    from onnxruntime.quantization import QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from .onnx_export import export_onnx

    buf = io.BytesIO()
    export_onnx(model, buf)
    key = hashlib.sha256(buf.getvalue() + RECIPE.encode()).hexdigest()[:16]
    cached = CACHE / f"detector-int8-{key}.onnx"
    if cached.exists():
        return cached.read_bytes()
    with tempfile.TemporaryDirectory() as tmp:
        fp32, pre, out = (pathlib.Path(tmp) / n for n in ("fp32.onnx", "pre.onnx", "int8.onnx"))
        fp32.write_bytes(buf.getvalue())
        # symbolic shape inference cannot follow the dynamic input size; ONNX's own inference is enough
        quant_pre_process(str(fp32), str(pre), skip_symbolic_shape=True)
        quantize_static(
            str(pre),
            str(out),
            _calibration_reader(),
            quant_format=QuantFormat.QDQ,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            per_channel=True,
            reduce_range=True,
            nodes_to_exclude=_head_convs(pre),
        )
        data = out.read_bytes()
    CACHE.mkdir(parents=True, exist_ok=True)
    tmp_path = cached.with_suffix(".partial")
    tmp_path.write_bytes(data)
    tmp_path.replace(cached)  # atomic: a parallel process never reads half a file
    return data

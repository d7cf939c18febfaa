"""Detection-only frames per second at 850x250 and 950x500, batch 1 and 8, torch, onnxruntime and onnxruntime-int8.

    python -m benchmarks.detector [--frames 32] [--json]

Synthetic emulsion frames at the two sizes; the timing covers padding,
the network, decoding, thresholding and NMS (2 CPU threads).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vision.options import BACKENDS


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.detector", description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=32)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(2)
    from vision.detect.detector import Detector

    rng = np.random.default_rng(0)
    results = []
    for backend in BACKENDS:
        for batch in (1, 8):
            det = Detector(backend=backend, batch=batch)
            for shape in ((250, 850), (500, 950)):
                frames = [rng.integers(0, 255, shape, dtype=np.uint8) for _ in range(a.frames)]
                det(frames[:batch])  # warm-up
                t = time.perf_counter()
                det(frames)
                fps = a.frames / (time.perf_counter() - t)
                results.append(
                    {"backend": backend, "shape": [shape[1], shape[0]], "batch": batch, "fps": round(fps, 2)}
                )
                print(f"{backend:12s} {shape[1]}x{shape[0]} batch {batch}: {fps:.1f} fps")
    if a.json:
        print(json.dumps({"results": results}))


if __name__ == "__main__":
    main()

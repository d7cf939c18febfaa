"""Detect+track frames per second of both channels, from frames on disk.

    python -m benchmarks.pipeline [--backend onnxruntime-int8] [--arch auto] [--json]

Reads runs/simple_channel/frames.h5 and runs/tapered_channel/frames.h5 (made
by the pipelines; other files with --simple / --tapered). Times, on the same
frames: detection alone (YOLOv3-tiny, batched), tracking alone (embedder +
DeepSORT, the image centroids) and the two together including reading the
frames from HDF5. Tracking is the pipelines': the droplets the detector
missed tracked too and the lineage read from the regions as it goes
(``complete=True``, ``lineage``); ``track_plain`` and ``detect_track_plain``
time it without those, alone and end to end, in the same run, for their
cost. The embedder is always on, the heavier setting (the tapered
pipeline's default is motion only, which is faster).
``--json`` prints one JSON object last:
``{"results": [{"scenario", "device", "backend", "detect_fps", "track_fps", "track_plain_fps",
"detect_track_fps", "detect_track_plain_fps"}, ...]}``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

from vision.options import add_arch_option, add_backend_option, torch_device


def measure(path, backend, device, repeats=2):
    from pipelines.detection_stage import detect_all
    from pipelines.sources import ArraySource, FramesFileSource
    from pipelines.tracking_stage import track_all, track_with_lineage
    from vision.detect.detector import Detector
    from vision.embed.embedder import Embedder

    detector = Detector(backend=backend, device=device)
    embedder = Embedder(device=device)
    source = FramesFileSource(path)
    frames = ArraySource(np.stack(list(source)))  # in memory: detection and tracking without the disk
    n = len(frames)
    detector(list(frames)[: detector.batch])  # warm-up
    best = dict.fromkeys(("detect", "track", "track_plain", "both", "both_plain"), 1e9)

    def tracked(source, dets):
        """The pipelines' tracking and lineage; (rows, seconds embedding, seconds tracking)."""
        rows, t_emb, t_trk, lineage = track_with_lineage(source, dets, embedder, progress=False)
        t0 = time.perf_counter()
        lineage.events({int(r[1]) for r in rows})
        return rows, t_emb, t_trk + time.perf_counter() - t0

    for _ in range(repeats):
        dets, t_det = detect_all(detector, frames, progress=False)
        _, t_emb, t_trk = tracked(frames, dets)
        _, p_emb, p_trk = track_all(frames, dets, embedder, progress=False)
        t0 = time.perf_counter()
        d2, _ = detect_all(detector, source, progress=False)  # from disk, end to end
        tracked(source, d2)
        both = time.perf_counter() - t0
        t0 = time.perf_counter()
        d3, _ = detect_all(detector, source, progress=False)
        track_all(source, d3, embedder, progress=False)
        both_plain = time.perf_counter() - t0
        best = {
            "detect": min(best["detect"], t_det),
            "track": min(best["track"], t_emb + t_trk),
            "track_plain": min(best["track_plain"], p_emb + p_trk),
            "both": min(best["both"], both),
            "both_plain": min(best["both_plain"], both_plain),
        }
    source.close()
    return n, {k: n / v for k, v in best.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.pipeline", description=__doc__.split("\n\n")[0])
    ap.add_argument("--simple", default="runs/simple_channel/frames.h5")
    ap.add_argument("--tapered", default="runs/tapered_channel/frames.h5")
    add_backend_option(ap)
    add_arch_option(ap)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from lbtrack.resources import machine_name

    device = torch_device(a.arch)
    results = []
    for scenario, path in (("simple_channel", a.simple), ("tapered_channel", a.tapered)):
        if not pathlib.Path(path).exists():
            print(
                f"error: {path} not found: run python -m pipelines.{scenario} first, or pass --"
                f"{scenario.split('_')[0]} FILE",
                file=sys.stderr,
            )
            return 2
        n, fps = measure(path, a.backend, device)
        results.append(
            {
                "scenario": scenario,
                "device": f"{device}: {machine_name()}",
                "backend": a.backend,
                "frames": n,
                "embedder": "on",
                "detect_fps": round(fps["detect"], 2),
                "track_fps": round(fps["track"], 2),
                "track_plain_fps": round(fps["track_plain"], 2),
                "detect_track_fps": round(fps["both"], 2),
                "detect_track_plain_fps": round(fps["both_plain"], 2),
            }
        )
        print(
            f"{scenario}: detect {fps['detect']:.1f} fps, track {fps['track']:.1f} fps (without the missed droplets "
            f"and the lineage {fps['track_plain']:.1f}), detect+track "
            f"{fps['both']:.1f} fps ({fps['both'] / fps['both_plain']:.2f}x the same without them, "
            f"{fps['both_plain']:.1f}; {n} frames, {a.backend} on {device})"
        )
    if a.json:
        print(json.dumps({"results": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

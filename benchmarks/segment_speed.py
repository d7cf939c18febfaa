"""The classical segmentation's speed on the real scenes, one process, beside the network's in the same run.

    python -m benchmarks.segment_speed [--repeats 3]

Each image of ``../shared/data/real/microfluidic_scenes/`` is segmented by
the hypothesis (and partners) vision.detect.segment_look chooses on it,
whatever look pipelines.track would run there, in this process (no worker
processes): the best of ``--repeats`` timings an image. The network's pixel
rate on 850x250 channel frames (benchmarks.real.network_pixel_rate) is
measured in the same run, the peer the speed target is a ratio to.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.segment_speed", description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3, help="timings an image, the best kept (default 3)")
    p.add_argument("--backend", default="onnxruntime-int8", help="the network's backend (default onnxruntime-int8)")
    args = p.parse_args(argv)
    from PIL import Image

    from benchmarks.real import Looks, network_pixel_rate
    from benchmarks.real_reference import REAL
    from vision.detect.segment_look import SegmentationDetector, choose_hypothesis

    paths = sorted((REAL / "microfluidic_scenes").glob("*.*"))
    if not paths:
        raise SystemExit(f"no images in {REAL / 'microfluidic_scenes'}")
    total = pixels = 0.0
    for path in paths:
        grey = np.asarray(Image.open(path).convert("L"))
        choice = choose_hypothesis([grey])
        detector = SegmentationDetector(choice.hypothesis, choice.partners)
        detector.one(grey)
        best = np.inf
        for _ in range(args.repeats):
            t = time.perf_counter()
            detector.one(grey)
            best = min(best, time.perf_counter() - t)
        total, pixels = total + best, pixels + grey.size
        print(f"{path.name:20s} {choice.hypothesis.name:45s} {best * 1e3:7.1f} ms")
    peer = network_pixel_rate(Looks("auto", args.backend))
    rate = pixels / total
    print(f"all {len(paths)}: {total:.3f} s, {rate / 1e6:.2f} Mpx/s", end="; ")
    print(f"the network on channel frames {peer / 1e6:.2f} Mpx/s: {rate / peer:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

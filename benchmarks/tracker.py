"""Tracker and embedder time per frame at 30, 100 and 300 droplets (2 CPU cores).

    python -m benchmarks.tracker [--frames 200] [--json]

Synthetic scene: droplets of 24 px on a jittered lattice drifting at 3 px per
frame (boxes with 0.5 px noise), rendered into a 950 x 500 frame for the
embedder. ``tracker_ms_per_frame`` is predict + update (association included,
features given when the embedder is on); ``embedder_ms_per_frame`` is crop
extraction + the CNN for all boxes of a frame.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vision.track.tracker import Tracker


def scene(n, frames, seed=0):
    rng = np.random.default_rng(seed)
    cols = int(np.ceil(np.sqrt(n * 2)))
    gx, gy = np.meshgrid(np.arange(cols) * 30.0, np.arange(int(np.ceil(n / cols))) * 30.0)
    base = np.stack([gx.ravel(), gy.ravel()], axis=1)[:n] + 20 + rng.uniform(-3, 3, (n, 2))
    drift = np.stack([3.0 * np.arange(frames), np.zeros(frames)], axis=1)
    centres = base[None] + drift[:, None] + rng.normal(0, 0.5, (frames, n, 2))
    return centres


def render(centres, shape=(500, 950), size=24):
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    img = np.full(shape, 20, np.uint8)
    for cx, cy in centres:
        if 0 <= cx < shape[1] and 0 <= cy < shape[0]:
            m = (xx - cx) ** 2 + (yy - cy) ** 2 < (size / 2) ** 2
            img[m] = 230
    return img


def run(n, frames, embedder=None):
    c = scene(n, frames)
    size = 24.0
    tracker = Tracker()
    t_track = t_embed = 0.0
    img = render(c[0] % [950, 500]) if embedder is not None else None
    for t in range(frames):
        boxes = np.column_stack([c[t] - size / 2, np.full((n, 2), size)])
        feats = None
        if embedder is not None:
            t0 = time.perf_counter()
            feats = embedder(img, np.column_stack([c[t] % [950, 500] - size / 2, np.full((n, 2), size)]))
            t_embed += time.perf_counter() - t0
        t0 = time.perf_counter()
        tracker.predict()
        tracker.update(boxes, None, feats)
        t_track += time.perf_counter() - t0
    return 1e3 * t_track / frames, (1e3 * t_embed / frames if embedder is not None else None)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.tracker", description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(2)
    from vision.embed.embedder import Embedder

    emb = Embedder()
    emb(np.zeros((64, 64), np.uint8), np.array([[10, 10, 20, 20]]))  # warm-up
    results = []
    for n in (30, 100, 300):
        for use in (False, True):
            tr, em = run(n, args.frames, emb if use else None)
            results.append(
                {
                    "droplets": n,
                    "embedder": use,
                    "tracker_ms_per_frame": round(tr, 3),
                    "embedder_ms_per_frame": None if em is None else round(em, 3),
                }
            )
            print(
                f"{n:4d} droplets, embedder {'on ' if use else 'off'}: tracker {tr:.2f} ms/frame"
                + (f", embedder {em:.2f} ms/frame" if em is not None else "")
            )
    if args.json:
        print(json.dumps({"results": results}))


if __name__ == "__main__":
    main()

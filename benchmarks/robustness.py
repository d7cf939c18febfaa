"""Robustness of tracking to the camera: each channel's frames inverted, at low contrast with noise, rescaled.

    python -m benchmarks.robustness [--simple runs/simple_channel/frames.h5]
        [--tapered runs/tapered_channel/frames.h5] [--frames N] [--json] [--out robustness.json]

The frames files are the default channel runs' (``python -m lbm simulate simple
--out runs/simple_channel``, or the pipelines). Each variant
(pipelines.robustness: inverted; contrast x0.35 plus noise of 6 grey levels;
simple 0.5x and 2x, tapered 0.7x and 1.5x) goes through pipelines.track's
stages (droplet size and look found from the first frames, detection at the
detector's scale, DeepSORT with the embedder where the channel's pipeline uses
it: simple; the tapered one tracks by motion, centroids) and is scored
against the solver's ground truth. Target (issue 13): every variant's MOTA within 0.03
of the native frames'. A missing frames file skips its channel with a note.
"""

from __future__ import annotations

import json
import pathlib
import sys

from lbtrack.cli_parser import CommandParser, positive_int, probability
from vision.options import add_embedder_option


def load(path, frames=None):
    """(frames uint8 (T, ny, nx), ground-truth rows) of a frames file, the first ``frames`` only if given."""
    from lbm.framefile import read_frames_file
    from pipelines.ground_truth import gt_rows, read_truth

    with read_frames_file(path) as h5:
        n = h5["frames"].shape[0] if frames is None else min(frames, h5["frames"].shape[0])
        truth, _, _ = read_truth(h5)
        imgs = h5["frames"][:n]
    gt = gt_rows(truth)
    return imgs, gt[gt[:, 0] < n]


def markdown(rows) -> str:
    out = [
        "| channel | variant | frame | droplets (est.) | scale | detector | MOTA | drop | IDF1 | HOTA | fps |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["MOTA"] is None:
            out.append(f"| {r['channel']} | {r['variant']} | | nothing detectable | | | | | | | |")
            continue
        out.append(
            f"| {r['channel']} | {r['variant']} | {r['frame_size'][0]}x{r['frame_size'][1]} | "
            f"{r['droplet_size_px']:.0f} px | {r['scale']:.3g} | {r['detector']} | {r['MOTA']:.3f} | "
            f"{r['mota_drop']:+.3f} | "
            f"{r['IDF1']:.3f} | {r['HOTA']:.3f} | {r['fps']:.1f} |"
        )
    return "\n".join(out)


def main(argv=None) -> int:
    p = CommandParser(prog="python -m benchmarks.robustness", description=__doc__.split("\n\n")[0])
    p.add_argument("--simple", default="runs/simple_channel/frames.h5", help="the simple channel's frames file")
    p.add_argument("--tapered", default="runs/tapered_channel/frames.h5", help="the tapered channel's frames file")
    p.add_argument("--frames", type=positive_int, help="only the first N frames of each (default all)")
    p.add_argument("--weights", help="one detector's weights (default: the better of the two shipped ones)")
    p.add_argument("--conf", type=probability, default=0.25, help="detector confidence threshold (default 0.25)")
    add_embedder_option(p)
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    p.add_argument("--out", help="also write the rows to this JSON file")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)

    from pipelines.robustness import robustness_table
    from pipelines.run import SPECS
    from vision.detect.detector import CAMERA_WEIGHTS, DEFAULT_WEIGHTS, Detector
    from vision.embed.embedder import Embedder

    def make(weights):
        return Detector(weights=weights, backend="onnxruntime-int8", conf_threshold=args.conf)

    # as pipelines.track: the native detector in the looks pipelines.scaling tries, and the camera-look one
    detector = make(args.weights or DEFAULT_WEIGHTS)
    camera = None if args.weights else make(CAMERA_WEIGHTS)
    embedder = None if args.embedder == "off" else Embedder()
    rows = []
    for channel, path in (("simple", args.simple), ("tapered", args.tapered)):
        if not pathlib.Path(path).exists():
            print(f"note: {path} not found; the {channel} channel is skipped", file=sys.stderr)
            continue
        try:
            frames, gt = load(path, args.frames)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        # each channel as its pipeline tracks it: the tapered one by motion only (pipelines.run.SPECS)
        use = embedder if SPECS[f"{channel}_channel"].embedder else None
        rows += robustness_table(frames, gt, channel, detector, camera, use, not args.no_progress)
    if not rows:
        print("error: no frames file found (give --simple / --tapered)", file=sys.stderr)
        return 2
    if args.out:
        pathlib.Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")
    print(json.dumps(rows, indent=1) if args.json else markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

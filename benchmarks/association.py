"""Association on held-out scenes: DeepSORT as published against the droplet-aware association.

    python -m benchmarks.association [--out runs/association] [--scenes 6] [--json] [--out-json FILE]

Held-out scenes, none of them tuned on: the tapered channel with packing seed
1 (60 frames; the default run is seed 0), the simple channel with unequal
pulses (seed 1, pulse_jitter 500 ts, 60 frames), and random training-style
scenes (lbm.training_scenes) with seeds from 90000, far from the seeds the
detector's training data uses (10000 + ...). Each is simulated once into
``--out`` (reused afterwards) and then tracked as ``pipelines.track`` tracks
(droplet size and look from the first frames, detection at the detector's
scale, DeepSORT with the embedder) twice on the same detections:
``deepsort`` (the detector's boxes, DeepSORT as published) and ``droplet``
(each detection takes the box and centroid of the droplet it matches in
the frame, vision.track.centroid.MeasuredDroplets, and fast tentative
tracks are matched by centre distance, the tracker's
``max_centre_distance``), and scored against the solver's ground truth.
``pipelines.track`` and the channel pipelines default to whichever scores
better here (``--association``).
"""

from __future__ import annotations

import json
import pathlib
import sys

from lbtrack.cli_parser import CommandParser, positive_int

HELD_OUT_SEED = 90_000


def held_out_scenarios(n_scenes: int) -> dict:
    """name -> scenario of every held-out scene."""
    from lbm.scenarios import SimpleChannel, TaperedChannel
    from lbm.training_scenes import TrainingScene

    out = {
        "tapered seed 1": TaperedChannel(seed=1, frames=60),
        "simple seed 1, jittered pulses": SimpleChannel(seed=1, pulse_jitter=500, frames=60),
    }
    for k in range(n_scenes):
        s = TrainingScene.draw(HELD_OUT_SEED + k)
        out[f"scene {s.seed} ({s.kind}, {s.nx}x{s.ny})"] = s
    return out


def frames_file(name, scenario, out: pathlib.Path) -> pathlib.Path:
    """The scene's frames file under ``out``, simulated if it is not there yet (resumed if interrupted)."""
    from pipelines.scene_dataset import simulate_once

    folder = out / name.split(" (")[0].replace(" ", "_").replace(",", "")
    simulate_once(scenario, folder)
    return folder / "frames.h5"


def markdown(rows) -> str:
    out = [
        "| scene | frames | association | MOTA | IDF1 | HOTA | IDSW | FN | FP |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['scene']} | {r['frames']} | {r['association']} | {r['MOTA']:.3f} | {r['IDF1']:.3f} | "
            f"{r['HOTA']:.3f} | {r['IDSW']} | {r['CLR_FN']} | {r['CLR_FP']} |"
        )
    return "\n".join(out)


def main(argv=None) -> int:
    p = CommandParser(prog="python -m benchmarks.association", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="runs/association", help="folder of the held-out frames files (reused)")
    p.add_argument("--scenes", type=int, default=6, help="random held-out scenes (default 6)")
    p.add_argument("--frames", type=positive_int, help="track only the first N frames of each")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    p.add_argument("--out-json", help="also write the rows to this JSON file")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)

    from benchmarks.robustness import load
    from pipelines.robustness import track_and_score
    from pipelines.tracking_stage import ASSOCIATIONS
    from vision.detect.detector import CAMERA_WEIGHTS, DEFAULT_WEIGHTS, Detector
    from vision.embed.embedder import Embedder

    def make(weights):
        return Detector(weights=weights, backend="onnxruntime-int8")

    detector, camera, embedder = make(DEFAULT_WEIGHTS), make(CAMERA_WEIGHTS), Embedder()
    rows = []
    for name, scenario in held_out_scenarios(args.scenes).items():
        path = frames_file(name, scenario, pathlib.Path(args.out))
        frames, gt = load(path, args.frames)
        for association in ASSOCIATIONS[::-1]:
            r = track_and_score(frames, gt, detector, camera, embedder, not args.no_progress, name, association)
            rows.append({"scene": name, "frames": len(frames), "association": association, **r})
            print(f"{name}: {association} MOTA {r['MOTA']:.3f} HOTA {r['HOTA']:.3f}", file=sys.stderr)
    for association in ASSOCIATIONS[::-1]:
        mine = [r for r in rows if r["association"] == association]
        mean = {k: sum(r[k] for r in mine) / len(mine) for k in ("MOTA", "IDF1", "HOTA")}
        rows.append(
            {"scene": "mean", "frames": sum(r["frames"] for r in mine), "association": association, **mean}
            | {k: sum(r[k] for r in mine) for k in ("IDSW", "CLR_FN", "CLR_FP")}
        )
    if args.out_json:
        pathlib.Path(args.out_json).write_text(json.dumps(rows, indent=1) + "\n")
    print(json.dumps(rows, indent=1) if args.json else markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``python -m pipelines.track INPUT``: detect and track droplets in any frames file, image folder or video.

    python -m pipelines.track runs/simple_channel/frames.h5 --out runs/my_tracks
    python -m pipelines.track my_experiment.mp4 --out runs/experiment
    python -m pipelines.track folder_of_pngs/ --out runs/experiment --no-video
    python -m pipelines.track my_experiment.mp4 --out runs/experiment --droplet-size 120

Writes detections.csv, tracks.txt (MOTChallenge), tracks.csv (trackpy-friendly),
track.json (the droplet size, the scale detected at, counts, speeds) and
video.mp4 into ``--out``. Any magnification: the typical droplet size is
estimated from the first frames (or given with --droplet-size PX) and frames
whose droplets are outside 28-50 px (what the detector finds best) are resampled to ~35 px for
detection; boxes and tracks are in the input's pixels. Camera frames the
network was not trained on (rimmed droplets, packed monolayers, foams,
backlit or binarised bubbles) are read by a classical segmentation instead
where the two disagree (--look; pipelines.scaling). When neither finds
droplets in the first frames, it says so and exits 3 (bad input: 2). No
ground truth needed; for scored runs on simulated channels use
``python -m pipelines.simple_channel`` / ``tapered_channel``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

from lbtrack.cli_parser import CommandParser, positive_float, probability
from vision.options import add_arch_option, add_backend_option, torch_device

from .atomic import replaced_atomically
from .detection_stage import detect_all, write_detections
from .scaling import LOOK_CHOICES, NothingDetectable, droplet_scale
from .sources import open_source
from .tracking_stage import add_association_option, rows_array, track_all


def main(argv=None) -> int:
    p = CommandParser(
        prog="python -m pipelines.track",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument("input", help="frames file (.h5), folder of images, or video file")
    p.add_argument("--out", required=True, help="output folder")
    add_backend_option(p)
    add_arch_option(p, what="the detector and the embedder (torch)")
    p.add_argument(
        "--weights",
        help="detector weights (.pt or Darknet .weights; default: the shipped native detector, on frames as "
        "they are, inverted or level-stretched, or the shipped camera-look one: whichever finds the droplets "
        "of the first frames best)",
    )
    p.add_argument("--cfg", help="detector Darknet cfg (default the shipped one)")
    p.add_argument(
        "--droplet-size",
        type=positive_float,
        metavar="PX",
        help="typical droplet diameter in input pixels (default: estimated from the first frames)",
    )
    p.add_argument(
        "--look",
        choices=LOOK_CHOICES,
        default="auto",
        help="auto: the network or the classical segmentation, whichever the first frames support "
        "(pipelines.scaling); network or segmentation: that one only (default auto)",
    )
    p.add_argument("--conf", type=probability, default=0.25, help="confidence threshold (default 0.25)")
    p.add_argument("--no-embedder", action="store_true", help="motion-only tracking (no appearance features)")
    add_association_option(p)
    p.add_argument("--fps", type=positive_float, default=20, help="frame rate of video.mp4 (default 20)")
    p.add_argument("--no-video", action="store_true", help="skip video.mp4")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    progress = not args.no_progress
    out = pathlib.Path(args.out)
    try:
        from vision.detect.detector import CAMERA_WEIGHTS, DEFAULT_CFG, DEFAULT_WEIGHTS, Detector
        from vision.detect.scale import ScaledDetector
        from vision.embed.embedder import Embedder
        from vision.track.mot_io import write_tracks

        source = open_source(args.input)
        device = torch_device(args.arch)

        def make(weights):
            return Detector(
                args.cfg or DEFAULT_CFG, weights, backend=args.backend, device=device, conf_threshold=args.conf
            )

        if args.weights:  # the user's detector, in the looks pipelines.scaling tries
            detector, scale = droplet_scale(
                make(args.weights), source, args.droplet_size, name=pathlib.Path(args.weights).name, look=args.look
            )
        else:
            native, camera = make(DEFAULT_WEIGHTS), make(CAMERA_WEIGHTS)
            detector, scale = droplet_scale(native, source, args.droplet_size, camera=camera, look=args.look)
        embedder = None if args.no_embedder else Embedder(device=device)
        out.mkdir(parents=True, exist_ok=True)
        dets, t_det = detect_all(ScaledDetector(detector, scale["scale"]), source, progress)
        n = len(dets)
        if n == 0:
            raise ValueError(f"{args.input}: no frames")
        with replaced_atomically(out / "detections.csv") as tmp:
            write_detections(tmp, dets)
        rows, t_emb, t_trk = track_all(
            source, dets, embedder, progress, dark=scale["dark_droplets"], association=args.association
        )
        with replaced_atomically(out / "tracks.txt", out / "tracks.csv") as (txt, csv):
            write_tracks(rows, txt, csv)
        tr = rows_array(rows)
        if not args.no_video:
            from .video import write_video

            tmp = out / "video.partial.mp4"
            write_video(tmp, source, tr, fps=args.fps, progress=progress)
            tmp.replace(out / "video.mp4")
        source.close()
        summary = {
            "input": str(args.input),
            "frames": n,
            "frame_size": [int(source.shape[1]), int(source.shape[0])],
            **scale,
            "detections": int(sum(map(len, dets))),
            "tracks": int(len(np.unique(tr[:, 1]))) if len(tr) else 0,
            "detect_fps": round(n / t_det, 2),
            "track_fps": round(n / max(t_emb + t_trk, 1e-9), 2),
            "backend": args.backend,
            "device": str(device),
            "association": args.association,
        }
        with replaced_atomically(out / "track.json") as tmp:
            tmp.write_text(json.dumps(summary, indent=1) + "\n")
    except NothingDetectable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except (ValueError, OSError, MemoryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted; finished files in {out} are kept", file=sys.stderr)
        return 130
    size, origin, which = scale["droplet_size_px"], scale["droplet_size_from"], scale["detector"]
    print(f"droplets ~{size:.0f} px ({origin}), detected at scale {scale['scale']:.3g} by the {which} detector")
    print(
        f"{n} frames ({source.kind}, {source.shape[1]}x{source.shape[0]}): {sum(map(len, dets))} detections, "
        f"{len(np.unique(tr[:, 1]))} tracks; detect {n / t_det:.1f} fps, track {n / (t_emb + t_trk):.1f} fps "
        f"({args.backend}, {device}) -> {out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

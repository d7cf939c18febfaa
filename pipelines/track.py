"""``python -m pipelines.track INPUT``: detect and track droplets in any frames file, image folder, stack or video.

    python -m pipelines.track runs/simple_channel/frames.h5 --out runs/my_tracks
    python -m pipelines.track my_experiment.mp4 --out runs/experiment --um-per-px 1.6 --fps 2000
    python -m pipelines.track folder_of_pngs/ --out runs/experiment --no-video
    python -m pipelines.track stack.tif --out runs/experiment --droplet-size 120

Writes detections.csv, tracks.txt (MOTChallenge), tracks.csv (boxes and
centroids), trajectories.csv (trackpy's columns: frame, particle, x, y, size,
mass, ..., velocities, and um / s columns when --um-per-px and --fps are
given: pipelines.tables), events.csv and res_track.txt (births, break-ups and
merges found: pipelines.lineage_stage), report.html (the look chosen, a
snapshot with ids, trajectories, droplets per frame, sizes), track.json (the
droplet size, the scale detected at, the calibration, counts, speeds) and
video.mp4 into ``--out``. Inputs: a frames file, a folder of images (natural
order: f2 before f10), one image, a TIFF stack (multi-page, ImageJ, OME) or a
video (AVI, MP4, ...). Any magnification: the typical droplet size is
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
import dataclasses
import json
import pathlib
import sys

import numpy as np

from lbtrack.cli_parser import USER_ERRORS, CommandParser, check_folder, error_line, positive_float
from vision.options import (
    DEFAULT_BACKEND,
    add_arch_option,
    add_backend_option,
    add_detector_options,
    add_embedder_option,
    torch_device,
)

from .atomic import replaced_atomically
from .detection_stage import detect_all, write_detections
from .scaling import LOOK_CHOICES, NothingDetectable, droplet_scale, video_detector
from .size_distribution import reads_phase_fraction
from .sources import is_solver_frames, open_source, probe_frames
from .tracking_stage import add_association_option, rows_array, track_all

#: DeepSORT's confirmation age (frames); a shorter input confirms its droplets in as many frames as it has
N_INIT = 3


@dataclasses.dataclass
class Tracked:
    """What :func:`track_source` found: per-frame detections, track rows and how.

    detections: per frame an (N, 5) array (x, y, w, h, confidence), top-left boxes in input px;
    rows: track rows as pipelines.tracking_stage.COLUMNS (frame, track_id, x, y, w, h, confidence, cx, cy);
    settings: the look, droplet size and scale chosen (pipelines.scaling.droplet_scale);
    seconds: time spent detecting, embedding and tracking.
    """

    detections: list
    rows: list
    settings: dict
    seconds: dict


#: the network's confidence threshold on the solver's frames, and on camera frames (images, stacks, videos),
#: where its less sure boxes are mostly the gaps between droplets, not droplets (BENCHMARKS.md, "Camera
#: frames: the network's threshold"); those sized like the sure ones are kept (detector.size_consistent)
SOLVER_CONF, CAMERA_CONF = 0.25, 0.5
CONF_HELP = (
    f"the network's confidence threshold (default {SOLVER_CONF} on a frames file of the solver, "
    f"{CAMERA_CONF} on camera frames: images, stacks, videos)"
)


def confidence_threshold(source) -> float:
    """The network's confidence threshold for ``source``: SOLVER_CONF on a frames file, else CAMERA_CONF."""
    return SOLVER_CONF if is_solver_frames(source) else CAMERA_CONF


def detect_source(
    source,
    *,
    weights=None,
    cfg=None,
    backend=DEFAULT_BACKEND,
    arch="auto",
    conf=None,
    droplet_size=None,
    look="auto",
    progress=True,
) -> tuple[list, dict, float]:
    """(per-frame detections, settings, seconds detecting) of every frame of ``source``.

    The look and scale are chosen from the first frames (pipelines.scaling.droplet_scale): the shipped
    native and camera-look detectors or ``weights``, and the classical segmentation. ``conf``: the
    network's confidence threshold; None, :func:`confidence_threshold`'s, and on camera frames boxes down
    to SOLVER_CONF sized like the sure ones (vision.detect.detector.size_consistent).
    """
    from vision.detect.detector import CAMERA_WEIGHTS, DEFAULT_CFG, DEFAULT_WEIGHTS, Detector
    from vision.detect.rims import RimGrown

    device = torch_device(arch)
    # camera frames' default: the less sure boxes sized like the sure ones kept too (detector.size_consistent)
    rescue = SOLVER_CONF if conf is None and confidence_threshold(source) == CAMERA_CONF else None
    conf = confidence_threshold(source) if conf is None else conf

    def make(w):
        return Detector(
            cfg or DEFAULT_CFG, w, backend=backend, device=device, conf_threshold=conf, rescue_threshold=rescue
        )

    probe = probe_frames(source)  # read once: the look's choice and the exposure's reference
    if weights:  # the user's detector, in the looks pipelines.scaling tries
        name = pathlib.Path(weights).name
        detector, scale = droplet_scale(make(weights), source, droplet_size, name=name, look=look, probe=probe)
    else:
        detector, scale = droplet_scale(
            make(DEFAULT_WEIGHTS), source, droplet_size, camera=make(CAMERA_WEIGHTS), look=look, probe=probe
        )
    run = video_detector(detector, scale, source, own_weights=bool(weights), probe=probe)
    dets, seconds = detect_all(run, source, progress)
    if not dets:
        raise ValueError(f"{source.path}: no frames")
    settings = {"backend": backend, "device": device, "conf": conf, "rescue_conf": rescue}
    return dets, scale | settings | {"rims_grown": isinstance(run, RimGrown)}, seconds


def track_source(source, *, embedder=True, association="droplet", progress=True, **detect) -> Tracked:
    """Detect (:func:`detect_source`, with ``detect``'s keywords) and track every frame of ``source``.

    ``embedder``: DeepSORT's appearance features (False: motion only). An input shorter than
    N_INIT frames (one image) confirms its droplets in as many frames as it has.
    """
    dets, settings, t_det = detect_source(source, progress=progress, **detect)
    embed = None
    if embedder:
        from vision.embed.embedder import Embedder

        embed = Embedder(device=settings["device"])
    rows, t_emb, t_trk = track_all(
        source,
        dets,
        embed,
        progress,
        dark=settings["dark_droplets"],
        association=association,
        n_init=min(N_INIT, len(dets)),
        phase_fraction=reads_phase_fraction(settings, source),
    )
    return Tracked(
        dets, rows, settings | {"association": association}, {"detect": t_det, "embed": t_emb, "track": t_trk}
    )


def main(argv=None) -> int:
    p = CommandParser(
        prog="python -m pipelines.track",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument("input", help="frames file (.h5), folder of images, image, TIFF stack or video file")
    p.add_argument("--out", required=True, help="output folder")
    add_backend_option(p)
    add_arch_option(p, what="the detector and the embedder (torch)")
    add_detector_options(
        p,
        "detector weights (.pt or Darknet .weights; default: the shipped native detector, on frames as "
        "they are, inverted or level-stretched, or the shipped camera-look one: whichever finds the droplets "
        "of the first frames best)",
        conf_help=CONF_HELP,
    )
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
    add_embedder_option(p)
    add_association_option(p)
    p.add_argument("--um-per-px", type=positive_float, metavar="UM", help="image scale: positions and sizes in um too")
    p.add_argument("--fps", type=positive_float, help="the recording's frame rate: times in s, velocities per s too")
    p.add_argument("--video-fps", type=positive_float, default=20, help="frame rate of video.mp4 (default 20)")
    p.add_argument("--no-video", action="store_true", help="skip video.mp4")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    progress = not args.no_progress
    out = pathlib.Path(args.out)
    try:
        from vision.track.mot_io import write_tracks
        from vision.track.region_lineage import RegionLineage

        from .lineage_stage import write_lineage
        from .tables import tracks_table, write_table
        from .track_report import track_figures, write_track_report

        source = open_source(args.input)
        check_folder(out)  # refused before the work, not after it
        tracked = track_source(
            source,
            weights=args.weights,
            cfg=args.cfg,
            backend=args.backend,
            arch=args.arch,
            conf=args.conf,
            droplet_size=args.droplet_size,
            look=args.look,
            embedder=args.embedder == "on",
            association=args.association,
            progress=progress,
        )
        dets, rows, scale = tracked.detections, tracked.rows, tracked.settings
        n = len(dets)
        out.mkdir(parents=True, exist_ok=True)
        with replaced_atomically(out / "detections.csv") as tmp:
            write_detections(tmp, dets)
        with replaced_atomically(out / "tracks.txt", out / "tracks.csv") as (txt, csv):
            write_tracks(rows, txt, csv)
        from .size_distribution import tracked_areas

        # camera frames' grey levels are no phase fraction: their areas are the boxes' ellipses, and their
        # events are read from the tracks alone
        phase = reads_phase_fraction(scale, source)
        regions = RegionLineage() if phase else None
        areas = tracked_areas(iter(source) if phase else [], rows_array(rows), scale["dark_droplets"], regions)
        lineage = write_lineage(out, rows, n, areas, regions)
        table = tracks_table(rows, source, scale["dark_droplets"], um_per_px=args.um_per_px, fps=args.fps)
        with replaced_atomically(out / "trajectories.csv") as tmp:
            write_table(table, tmp)
        tr = rows_array(rows)
        if not args.no_video:
            from .video import write_video

            tmp = out / "video.partial.mp4"
            write_video(tmp, source, tr, fps=args.video_fps, progress=progress)
            tmp.replace(out / "video.mp4")
        t = tracked.seconds
        summary = {
            "input": str(args.input),
            "input_kind": source.kind,
            "frames": n,
            "frame_size": [int(source.shape[1]), int(source.shape[0])],
            **scale,
            "um_per_px": args.um_per_px,
            "fps": args.fps,
            "detections": int(sum(map(len, dets))),
            "tracks": int(len(np.unique(tr[:, 1]))) if len(tr) else 0,
            "births": sum(e.kind == "birth" for e in lineage),
            "breakups": sum(e.kind == "breakup" for e in lineage),
            "merges": sum(e.kind == "merge" for e in lineage),
            "detect_fps": round(n / t["detect"], 2),
            "track_fps": round(n / max(t["embed"] + t["track"], 1e-9), 2),
        }
        with replaced_atomically(out / "track.json") as tmp:
            tmp.write_text(json.dumps(summary, indent=1) + "\n")
        figs = track_figures(out, source, tr, dets, table, areas, lineage)
        with replaced_atomically(out / "report.html") as tmp:
            write_track_report(tmp, summary, table, figs)
        source.close()
    except NothingDetectable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except USER_ERRORS as exc:
        print(f"error: {error_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted; finished files in {out} are kept", file=sys.stderr)
        return 130
    size, origin, which = scale["droplet_size_px"], scale["droplet_size_from"], scale["detector"]
    print(f"droplets ~{size:.0f} px ({origin}), detected at scale {scale['scale']:.3g} by the {which} detector")
    print(
        f"{n} frames ({source.kind}, {source.shape[1]}x{source.shape[0]}): {summary['detections']} detections, "
        f"{summary['tracks']} tracks; detect {summary['detect_fps']:.1f} fps, track {summary['track_fps']:.1f} fps "
        f"({args.backend}, {scale['device']}) -> {out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

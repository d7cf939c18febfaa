"""One pipeline run: simulate -> detect -> track -> validate -> report, into a run folder.

The run folder (``../shared/DESIGN.md``): frames.h5, detections.csv,
tracks.txt, gt.txt, tracks.csv, metrics.json, report.html, the figures
(*.png) and video.mp4. Every stage writes its files when it finishes, so a
Ctrl-C leaves the files of the finished stages usable (and a simulation
interrupted mid-way resumes from its checkpoint on the next run).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import pathlib
import sys

import numpy as np

from lbm.backend import ARCHES
from lbm.errors import InstabilityError
from lbtrack.cli_parser import CommandParser, positive_int
from lbtrack.resources import CPU_THREADS_ENV, cpu_threads, machine_name
from vision.options import add_arch_option, add_backend_option, add_detector_options, add_embedder_option, torch_device

from . import figures
from .atomic import replaced_atomically
from .detection_recall import recall_by_shape
from .detection_stage import detect_all, write_detections
from .ground_truth import gt_rows, per_frame_boxes, read_truth, write_gt
from .lineage_stage import write_lineage
from .metrics_schema import SCHEMA_VERSION, check_metrics
from .mot_metrics import metric_classes, tracking_metrics
from .physics_metrics import physics_metrics
from .report import write_metrics, write_report
from .size_distribution import size_metrics, tracked_areas, uncut
from .sources import FramesFileSource
from .tracking_stage import add_association_option, rows_array, track_all, track_with_lineage
from .velocity_field import events_along, velocity_metrics

# The ablations of a report: stable ids (metrics.json keys), with the label the report shows.
ABLATIONS = {
    "motion_only": "DeepSORT without the embedder (motion only)",
    "with_embedder": "DeepSORT with the embedder",
    "ground_truth_boxes": "DeepSORT (motion only) on the ground-truth boxes: the tracker's ceiling",
    "deepsort": "DeepSORT as published: the detector's boxes, IoU and appearance stages only",
    "droplet_association": "droplet-aware association: measured boxes and centroids, centre-distance stage",
    "paper_detector": "detector trained on the paper's recipe",
}


@dataclasses.dataclass(frozen=True)
class PipelineSpec:
    """What differs between the two pipelines: the solver scenario and the validation targets."""

    name: str  # run-folder / report name
    scenario: str  # lbm.scenarios key
    targets: dict  # metric -> minimum (or maximum for errors)
    embedder: bool = True  # DeepSORT's appearance features by default (--embedder overrides)


SPECS = {
    "simple_channel": PipelineSpec(
        "simple_channel", "simple", {"MOTA": 0.95, "IDF1": 0.95, "HOTA": 0.85, "centroid_rmse_px": 1.0, "ap50": 0.95}
    ),
    # In the tapered channel's dense packing of look-alike droplets the appearance cost
    # picks wrong neighbours inside the motion gate: with each of three successive
    # detectors, tracking without the embedder kept more identities (IDF1 0.714 vs
    # 0.699, 0.820 vs 0.787, 0.849 vs 0.797; BENCHMARKS.md), so motion only is its default
    # and the embedder is an ablation row of its report.
    "tapered_channel": PipelineSpec(
        "tapered_channel",
        "tapered",
        {"MOTA": 0.90, "IDF1": 0.85, "HOTA": 0.75, "centroid_rmse_px": 2.0, "ap50": 0.90},
        embedder=False,
    ),
}
MAXIMA = ("centroid_rmse_px",)  # targets that are upper bounds
EVENTS_BIN_PX = 50  # streamwise bins of the break-up and merge rates along the channel


def parser(spec: PipelineSpec) -> argparse.ArgumentParser:
    p = CommandParser(
        prog=f"python -m pipelines.{spec.name}",
        description=f"The {spec.name.replace('_', ' ')} end to end: simulate (or reuse frames) -> detect "
        "(YOLOv3-tiny) -> track (DeepSORT) -> validate against the solver's ground truth -> "
        "report.html, metrics.json, video.mp4 in the run folder.",
    )
    p.add_argument("--out", help=f"run folder (default runs/{spec.name}, runs/{spec.name}_quick with --quick)")
    p.add_argument("--frames", metavar="FILE", help="use this frames file instead of simulating")
    p.add_argument("--resimulate", action="store_true", help="simulate again even if the run folder has frames")
    p.add_argument("--quick", action="store_true", help="small domain, few frames (about a minute)")
    p.add_argument("--n-frames", type=positive_int, help="frames to simulate (default: the scenario's)")
    add_arch_option(p, choices=ARCHES, what="the solver (Taichi) and the networks (torch: cuda or the CPU)")
    add_backend_option(p)
    add_detector_options(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the simulation's initial state (default 0)")
    p.add_argument(
        "--set",
        metavar="FIELD=VALUE",
        action="append",
        default=[],
        help=f"change a field of the {spec.scenario} scenario (lbm.scenarios), repeatable: "
        "--set u_inlet=0.05 --set A=0.03 (units of the field's docstring: lu, lu/ts, ts)",
    )
    p.add_argument(
        "--threads",
        type=positive_int,
        help="CPU threads for the solver, torch and ONNX Runtime (default all cores; a sweep sets it per point)",
    )
    add_embedder_option(p, spec.embedder, "" if spec.embedder else ": motion only is better in this dense packing")
    add_association_option(p)
    p.add_argument("--no-video", action="store_true", help="skip video.mp4")
    p.add_argument("--no-ablations", action="store_true", help="skip the ablation runs of the report")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


# ---------------------------------------------------------------------------------------------- stages
def _frames_file(spec, args, out: pathlib.Path) -> tuple[pathlib.Path, dict]:
    """Frames file of this run and the simulation summary (run now, or read from simulation.json)."""
    from lbm.framefile import read_frames_file
    from lbm.scenarios import SCENARIOS
    from lbm.simulate import changed_parameters, has_checkpoint, simulate

    if args.frames:
        path = pathlib.Path(args.frames)
        read_frames_file(path).close()  # clear error if it is not a frames file
        return path, {"reused": str(path)}
    cls = SCENARIOS[spec.scenario]
    knobs = {"seed": args.seed} | ({"frames": args.n_frames} if args.n_frames else {})
    knobs |= scenario_overrides(cls, args.set)
    scenario = cls.quick(**knobs) if args.quick else cls(**knobs)
    scenario.params()  # validate before anything is written
    path = out / "frames.h5"
    info_path = out / "simulation.json"
    resume = False
    if path.exists() and not args.resimulate:
        h5 = read_frames_file(path)
        with h5:
            stored = h5.attrs.get("scenario")
            config = json.loads(h5.attrs.get("scenario_config", "{}"))
            done = h5["frames"].shape[0]
        if stored != scenario.name:
            raise ValueError(f"{out} holds a {stored!r} simulation, not {scenario.name!r}: use another --out")
        changed = changed_parameters(config, scenario)
        if changed:
            raise ValueError(
                f"{path} was simulated with other parameters ({'; '.join(changed)}): use --resimulate or another --out"
            )
        if done >= scenario.frames:
            info = json.loads(info_path.read_text()) if info_path.exists() else {}
            return path, info | {"reused": str(path)}
        if not has_checkpoint(path):
            raise ValueError(f"{path} is incomplete and has no checkpoint: use --resimulate")
        resume = True
    summary = simulate(scenario, out, arch=args.arch, resume=resume, progress=not args.no_progress, overwrite=True)
    if summary["interrupted"]:
        raise KeyboardInterrupt
    info_path.write_text(json.dumps(summary, indent=1) + "\n")
    return path, summary


def scenario_overrides(cls, settings: list[str]) -> dict:
    """``["u_inlet=0.05", ...]`` -> {field: value} typed as the scenario dataclass declares; ValueError naming
    the field for an unknown field or a value of the wrong type."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out = {}
    for text in settings:
        key, sep, value = text.partition("=")
        key = key.strip()
        if not sep:
            raise ValueError(f"--set {text!r}: expected FIELD=VALUE")
        if key not in fields:
            raise ValueError(f"--set {key}: {cls.__name__} has no field {key!r} (fields: {', '.join(sorted(fields))})")
        out[key] = scenario_value(cls, key, value.strip())
    return out


def scenario_value(cls, key: str, value):
    """``value`` (text or number) as the type of scenario field ``key``; ValueError naming the field."""
    kind = {f.name: f for f in dataclasses.fields(cls)}[key].type
    kind = {"int": int, "float": float}.get(kind if isinstance(kind, str) else kind.__name__, float)
    if isinstance(value, bool):
        raise ValueError(f"{key} = {value!r}: must be a number")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{key} = {value!r}: must be a number") from None
    if not np.isfinite(number):
        raise ValueError(f"{key} = {value!r}: must be a finite number")
    if kind is int:
        if number != int(number):
            raise ValueError(f"{key} = {value!r}: must be an integer")
        return int(number)
    return number


def detector_for(args, weights=None):
    from vision.detect.detector import DEFAULT_CFG, DEFAULT_WEIGHTS, Detector

    return Detector(
        args.cfg or DEFAULT_CFG,
        weights or args.weights or DEFAULT_WEIGHTS,
        backend=args.backend,
        device=torch_device(args.arch),
        conf_threshold=args.conf,
    )


def validate(truth, events, dets, track_rows, n_frames, lineage=None) -> dict:
    """AP@0.5 of the detections, tracking metrics and physics checks of one detections+tracks pair
    (and the scores of the ``lineage`` found from those tracks: pipelines.physics_metrics)."""
    from vision.detect.average_precision import average_precision

    tr = rows_array(track_rows)
    out = {"ap50": average_precision(dets, per_frame_boxes(truth, n_frames)) if dets is not None else None}
    out |= tracking_metrics(gt_rows(truth), tr[:, :6], n_frames)
    phys, errors = physics_metrics(truth, events, tr, n_frames, lineage)
    return out | {"physics": phys, "_errors": errors}


def _target_table(spec, flat: dict):
    rows, verdict = [], {}
    for key, target in spec.targets.items():
        value = flat.get(key)
        sense = "<=" if key in MAXIMA else ">="
        ok = None if value is None else (value <= target if key in MAXIMA else value >= target)
        rows.append((key, value, target, sense))
        verdict[key] = ok
    return rows, verdict


@dataclasses.dataclass
class Run:
    """What the stages of one run hand each other; each stage fills in its own fields."""

    spec: PipelineSpec
    args: argparse.Namespace
    out: pathlib.Path
    progress: bool
    # simulation
    frames_path: pathlib.Path | None = None
    sim: dict = dataclasses.field(default_factory=dict)
    source: FramesFileSource | None = None
    truth: np.ndarray | None = None
    events: np.ndarray | None = None
    n: int = 0
    # detection
    detector: object = None
    dets: list = dataclasses.field(default_factory=list)
    t_det: float = 0.0
    # tracking
    use_embedder: bool = False
    embedder: object = None
    rows: list = dataclasses.field(default_factory=list)
    t_emb: float = 0.0
    t_trk: float = 0.0
    lineage: list = dataclasses.field(default_factory=list)  # births, break-ups, merges found (lineage_stage)
    # validation
    scores: dict = dataclasses.field(default_factory=dict)
    physics: dict = dataclasses.field(default_factory=dict)
    centroid_errors: np.ndarray | None = None
    areas: np.ndarray | None = None  # px^2 of each track row (pipelines.size_distribution)
    velocity_fields: dict | None = None  # the compared fields per bin, for the figure (pipelines.velocity_field)
    ablations: dict = dataclasses.field(default_factory=dict)
    robustness: list = dataclasses.field(default_factory=list)
    flicker: dict = dataclasses.field(default_factory=dict)  # labelling flicker undone (lbm.flicker)
    target_table: list = dataclasses.field(default_factory=list)  # (metric, value, target, sense)
    verdict: dict = dataclasses.field(default_factory=dict)  # metric -> met (None: not measured)

    @property
    def tracks(self) -> np.ndarray:
        return rows_array(self.rows)


def simulation_stage(run: Run) -> None:
    """Simulate (or reuse) the frames and read their ground truth."""
    run.frames_path, run.sim = _frames_file(run.spec, run.args, run.out)
    run.source = FramesFileSource(run.frames_path)
    run.n = len(run.source)
    run.truth, run.events, run.flicker = read_truth(run.source.h5)
    run.sim.setdefault("arch", run.source.h5.attrs.get("arch", "unknown"))
    run.sim.setdefault("kernel", run.source.h5.attrs.get("kernel", "unknown"))  # files before 2026-12-15 say none
    print(
        f"[1/5] frames: {run.frames_path} ({_how_simulated(run.sim)}, {run.n} frames, "
        f"lbm arch {run.sim['arch']}, {run.sim['kernel']} kernel)"
    )


def _how_simulated(sim: dict) -> str:
    if "reused" in sim:
        return "reused"
    return f"resumed at frame {sim['resumed_at_frame']}" if sim.get("resumed_at_frame") else "simulated"


def detection_stage(run: Run) -> None:
    run.detector = detector_for(run.args)
    run.dets, run.t_det = detect_all(run.detector, run.source, run.progress)
    with replaced_atomically(run.out / "detections.csv") as tmp:
        write_detections(tmp, run.dets)
    print(
        f"[2/5] detections.csv: {sum(map(len, run.dets))} boxes, {run.n / run.t_det:.1f} fps "
        f"({run.args.backend}, {run.detector.device})"
    )


def tracking_stage(run: Run) -> None:
    from vision.embed.embedder import Embedder
    from vision.track.mot_io import write_tracks

    run.use_embedder = run.args.embedder == "on"
    # the embedder also serves the ablation that runs the other way
    if run.use_embedder or not run.args.no_ablations:
        run.embedder = Embedder(device=run.detector.device)
    # the solver's frames: the droplets the detector missed are measured in them (the events' satellites)
    run.rows, run.t_emb, run.t_trk, regions = track_with_lineage(
        run.source,
        run.dets,
        run.embedder if run.use_embedder else None,
        run.progress,
        association=run.args.association,
    )
    with replaced_atomically(run.out / "tracks.txt", run.out / "tracks.csv", run.out / "gt.txt") as (txt, csv, gt):
        write_tracks(run.rows, txt, csv)
        write_gt(gt, run.truth)
    run.areas = tracked_areas(iter(run.source), run.tracks)
    run.lineage = write_lineage(run.out, run.rows, run.n, run.areas, regions)
    print(
        f"[3/5] tracks.txt, tracks.csv: {len(np.unique(run.tracks[:, 1]))} tracks, "
        f"{run.n / (run.t_emb + run.t_trk):.1f} fps; gt.txt; events.csv, res_track.txt: "
        f"{sum(e.kind == 'breakup' for e in run.lineage)} break-ups, "
        f"{sum(e.kind == 'merge' for e in run.lineage)} merges"
    )


def _ablations(run: Run) -> dict:
    """The same frames through other trackers and detectors, keyed by ``ABLATIONS`` ids."""
    out = {}
    other = "motion_only" if run.use_embedder else "with_embedder"
    rows, _, _ = track_all(
        run.source,
        run.dets,
        None if run.use_embedder else run.embedder,
        run.progress,
        desc="track (no embedder)" if run.use_embedder else "track (embedder)",
        association=run.args.association,
        complete=True,
    )
    out[other] = validate(run.truth, run.events, None, rows, run.n)
    droplet = run.args.association == "droplet"
    other = "deepsort" if droplet else "droplet_association"
    rows, _, _ = track_all(
        run.source,
        run.dets,
        run.embedder if run.use_embedder else None,
        run.progress,
        desc=f"track ({ABLATIONS[other]})",
        association="deepsort" if droplet else "droplet",
    )
    out[other] = validate(run.truth, run.events, None, rows, run.n)
    oracle = [np.column_stack([b, np.ones(len(b))]) for b in per_frame_boxes(run.truth, run.n)]
    rows, _, _ = track_all(
        run.source, oracle, None, run.progress, desc="track (ground-truth boxes)", association="deepsort"
    )
    out["ground_truth_boxes"] = validate(run.truth, run.events, None, rows, run.n)
    from vision.detect.detector import PAPER_WEIGHTS

    if PAPER_WEIGHTS.exists() and not run.args.weights:
        dets, _ = detect_all(
            detector_for(run.args, PAPER_WEIGHTS), run.source, run.progress, desc="detect (paper recipe)"
        )
        rows, _, _ = track_all(
            run.source,
            dets,
            run.embedder if run.use_embedder else None,
            run.progress,
            desc="track (paper recipe)",
            association=run.args.association,
            complete=True,
        )
        out["paper_detector"] = validate(run.truth, run.events, dets, rows, run.n)
    return {
        key: {
            "label": ABLATIONS[key],
            **{k: v for k, v in a.items() if k not in ("physics", "_errors")},
            "centroid_rmse_px": a["physics"]["centroid_rmse_px"],
        }
        for key, a in out.items()
    }


def _robustness(run: Run) -> list[dict]:
    """The frames inverted, at low contrast with noise and rescaled, through pipelines.track's stages, scored."""
    from vision.detect.detector import CAMERA_WEIGHTS

    from .robustness import robustness_table

    embedder = run.embedder if run.use_embedder else None
    frames = np.asarray(run.source.frames[: run.n])
    camera = None if run.args.weights else detector_for(run.args, CAMERA_WEIGHTS)  # as pipelines.track
    return robustness_table(
        frames,
        gt_rows(run.truth),
        run.spec.scenario,
        run.detector,
        camera,
        embedder,
        run.progress,
        run.args.association,
    )


def validation_stage(run: Run) -> None:
    scores = validate(run.truth, run.events, run.dets, run.rows, run.n, lineage=run.lineage)
    run.centroid_errors = scores.pop("_errors")
    run.physics = scores.pop("physics")
    run.physics["sizes"] = size_metrics(run.truth, run.tracks, run.areas, run.source.shape[:2])
    run.physics["velocity"], run.velocity_fields = _velocity(run)
    run.physics["events_along"] = _events_along(run)
    run.scores = scores
    if not run.args.no_ablations:
        run.ablations = _ablations(run)
        run.robustness = _robustness(run)
    run.target_table, run.verdict = _target_table(run.spec, {**run.scores, **run.physics})
    print(
        "[4/5] "
        + ", ".join(
            f"{k} {v:.3f}{'' if run.verdict[k] else ' (target missed)'}"
            for k, v, _, _ in run.target_table
            if v is not None
        )
    )


def _velocity(run: Run) -> tuple[dict, dict | None]:
    """The tracked and exact velocity fields compared (pipelines.velocity_field), if the frames file has the
    solver's binned sums (files simulated before 2026-12-24 do not: ``{}``)."""
    h5 = run.source.h5
    if "velocity" not in h5 or h5["velocity"].shape[0] != run.n:
        return {}, None
    sums = h5["velocity"][()]
    bin_px = int(h5["velocity"].attrs["bin_px"])
    m = velocity_metrics(run.tracks, sums, run.source.shape[:2], int(h5.attrs["steps_per_frame"]), bin_px)
    return m, m.pop("_fields")


def _events_along(run: Run) -> dict:
    """Break-ups and merges per streamwise bin, the solver's and those found (pipelines.lineage_stage)."""
    from .event_metrics import true_events

    width = run.source.shape[1]
    true = true_events(run.events, run.truth)
    out: dict = {"bin_px": EVENTS_BIN_PX, "frames": run.n}
    for kind in ("breakup", "merge"):
        out[kind] = {
            "solver": events_along([e["x"] for e in true if e["kind"] == kind], width, EVENTS_BIN_PX).tolist(),
            "tracks": events_along([e.x for e in run.lineage if e.kind == kind], width, EVENTS_BIN_PX).tolist(),
        }
    return out


def _figures(run: Run) -> dict:
    out, tr, truth, n = run.out, run.tracks, run.truth, run.n
    figs = {
        "snapshot": out / "snapshot.png",
        "trajectories": out / "trajectories.png",
        "counts": out / "counts.png",
        "positions": out / "x_vs_time.png",
        "centroid_errors": out / "centroid_errors.png",
        "sizes": out / "sizes.png",
        "events": out / "events.png",
    }
    frames = run.source.frames
    snap_k = n // 2  # mid-run: the channel is full of droplets in both flows
    figures.snapshot(
        frames[snap_k], tr[tr[:, 0] == snap_k], figs["snapshot"], f"frame {snap_k}: tracked droplets with their ids"
    )
    centroids = np.stack([truth["frame"], truth["droplet_id"], truth["cx"], truth["cy"]], 1).astype(float)
    figures.trajectories(frames[0], tr, centroids, figs["trajectories"])
    figures.positions_in_time(tr, centroids, figs["positions"])
    n_tracked = np.bincount(tr[:, 0].astype(int), minlength=n) if len(tr) else np.zeros(n, int)
    figures.counts(np.bincount(truth["frame"], minlength=n), [len(d) for d in run.dets], n_tracked, figs["counts"])
    figures.centroid_histogram(run.centroid_errors, run.spec.targets["centroid_rmse_px"], figs["centroid_errors"])
    keep, true = uncut(tr, run.source.shape[:2]), ~truth["cut"]
    figures.areas_over_time(
        (tr[keep, 0], run.areas[keep]),
        figs["sizes"],
        truth=(truth["frame"][true], truth["area"][true]),
        ks=run.physics["sizes"]["ks_distance"],
    )
    from .event_metrics import true_events

    solver = [(e["frame"], e["kind"]) for e in true_events(run.events, truth)]
    found = [(e.frame, e.kind) for e in run.lineage]
    figures.event_timeline(solver, found, n, figs["events"])
    if figures.event_snapshots(frames, tr, run.lineage, out / "event_snapshots.png"):
        figs["event_snapshots"] = out / "event_snapshots.png"
    along = run.physics["events_along"]
    figs["events_along"] = out / "events_along.png"
    figures.events_along(
        {f"{side} {k}s": (k, along[k][side]) for k in ("breakup", "merge") for side in ("solver", "tracks")},
        along["bin_px"],
        n,
        figs["events_along"],
    )
    if run.velocity_fields is not None:
        (tx, ty, shown), (ex, ey) = run.velocity_fields["tracked"], run.velocity_fields["exact"]
        figs["velocity"] = out / "velocity_field.png"
        figures.velocity_field(
            frames[snap_k],
            [("from the tracks", tx, ty, shown), ("the solver's, over the dispersed nodes", ex, ey, shown)],
            run.physics["velocity"]["bin_px"],
            figs["velocity"],
            unit="lu/ts",
        )
    return figs


def _metrics(run: Run) -> dict:
    attrs = run.source.h5.attrs
    device = run.detector.device
    t_all = run.t_det + run.t_emb + run.t_trk
    return {
        "schema_version": SCHEMA_VERSION,
        "scenario": run.spec.name,
        "created": datetime.datetime.now().isoformat(timespec="seconds"),
        "machine": machine_name(),
        "frames": run.n,
        "shape": list(run.source.shape),
        "frames_file": str(run.frames_path),
        "scenario_config": json.loads(attrs.get("scenario_config", "{}")),
        "embedder": run.use_embedder,
        "association": run.args.association,
        "arch": {
            "lbm": run.sim["arch"],
            "lbm_kernel": run.sim["kernel"],
            "detector": f"{run.args.backend} on {device}",
            "tracker": f"numpy on CPU; embedder torch on {device}"
            if run.use_embedder
            else "numpy on CPU; motion only (no embedder)",
        },
        "simulation": run.sim,
        "detection": {
            "ap50": run.scores["ap50"],
            "boxes": int(sum(map(len, run.dets))),
            "recall_by_shape": recall_by_shape(run.truth, run.dets),
        },
        "tracking": {k: v for k, v in run.scores.items() if k != "ap50"},
        "physics": run.physics,
        "ground_truth_flicker": run.flicker,
        "ablations": run.ablations,
        "robustness": run.robustness,
        "speed": {
            "detect_fps": run.n / run.t_det,
            "track_fps": run.n / (run.t_emb + run.t_trk),
            "embed_s": run.t_emb,
            "tracker_s": run.t_trk,
            "detect_s": run.t_det,
            "detect_track_fps": run.n / t_all,
            "lbm_mlups": run.sim.get("mlups"),
        },
        "targets": run.spec.targets,
        "target_table": run.target_table,
        "pass": run.verdict,
    }


def report_stage(run: Run) -> None:
    figs = _figures(run)
    if not run.args.no_video:
        from .video import write_video

        tmp = run.out / "video.partial.mp4"
        write_video(tmp, run.source, run.tracks, progress=run.progress)
        tmp.replace(run.out / "video.mp4")
    metrics = check_metrics(_metrics(run), str(run.out))  # what the readers will expect, checked as written
    with replaced_atomically(run.out / "metrics.json", run.out / "report.html") as (metrics_tmp, report_tmp):
        write_metrics(metrics_tmp, metrics)
        write_report(report_tmp, metrics, figs)
    print(f"[5/5] {run.out / 'report.html'}, metrics.json{', video.mp4' if not run.args.no_video else ''}")


# the run, in order: (name in messages, stage)
STAGES = (
    ("simulation", simulation_stage),
    ("detection", detection_stage),
    ("tracking", tracking_stage),
    ("validation", validation_stage),
    ("report", report_stage),
)


def main(name: str, argv=None) -> int:
    """Run the pipeline ``name`` (a ``SPECS`` key) with command-line arguments ``argv``; the exit code."""
    spec = SPECS[name]
    args = parser(spec).parse_args(argv)
    out = pathlib.Path(args.out or f"runs/{spec.name}{'_quick' if args.quick else ''}")
    run = Run(spec, args, out, progress=not args.no_progress)
    stage = "set-up"
    if args.threads:
        os.environ[CPU_THREADS_ENV] = str(args.threads)  # read by the solver's and the detector's set-up
    try:
        if cpu_threads():
            import torch

            torch.set_num_threads(cpu_threads())
        metric_classes()  # before hours of simulation, not after
        out.mkdir(parents=True, exist_ok=True)
        for stage_name, work in STAGES:
            stage = stage_name  # named in the message if Ctrl-C comes
            work(run)
        return 0
    except KeyboardInterrupt:
        _cleanup_partial(out)
        print(
            f"\ninterrupted during the {stage}; the files of the finished stages in {out} are kept "
            "(run the same command again to continue)",
            file=sys.stderr,
        )
        return 130
    except (ValueError, OSError, MemoryError, InstabilityError) as exc:  # bad input, full disk, blow-up: one line
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if run.source is not None:
            run.source.close()


def _cleanup_partial(out: pathlib.Path) -> None:
    p = out / "video.partial.mp4"
    if p.exists():
        p.unlink()

"""``python -m pipelines.sweep.child FOLDER``: run the point that ``FOLDER/point.json`` describes.

Started by :func:`pipelines.sweep.point.run_point` on a worker. It

1. ends itself when its parent (the worker) dies: a lost worker's point is
   rescheduled elsewhere and must not go on writing the same folder;
2. holds ``FOLDER/point.lock`` while it works, waiting for a dying orphan to
   let go of it (so two attempts never overlap);
3. runs the pipeline into FOLDER (an interrupted simulation resumes from its
   checkpoint), summarises the flow from the frames' ground truth, deletes
   the frames if the sweep keeps results only, and writes ``result.json``
   last, atomically.

Exit code: the pipeline's (0 done, 2 a refusal it would repeat, ...).
"""

from __future__ import annotations

import json
import os
import pathlib
import resource
import socket
import sys
import threading
import time

from ..atomic import replaced_atomically
from ..metrics_schema import read_metrics
from .point import REQUEST, RESULT, finished, read_json
from .results import EVENT_KINDS

WATCH_S = 0.5  # how often the watchdog looks at the parent


def watch_parent() -> None:
    """A daemon thread that ends this process (exit 137) once its parent is gone."""
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(WATCH_S)
            if os.getppid() != parent:
                os._exit(137)

    threading.Thread(target=watch, daemon=True, name="watch-parent").start()


def hold_lock(folder: pathlib.Path) -> int:
    """Block until this process holds ``folder/point.lock``; the descriptor (released when we exit)."""
    fd = os.open(folder / "point.lock", os.O_CREAT | os.O_RDWR, 0o644)
    try:
        import fcntl
    except ImportError:  # Windows: no advisory locks; the scheduler alone keeps attempts apart
        return fd
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def outputs(metrics: dict, flow: dict) -> dict:
    """The point's outputs: sweep.csv's columns after the varied parameters."""
    tracking = metrics["tracking"]
    return {
        "droplets": flow["droplets"],
        "mean_diameter_lu": flow["mean_diameter"],
        "diameter_cv": flow["size_cv"],
        "mean_velocity_lu_per_ts": flow["mean_velocity"],
        "breakups": flow["breakups"],
        "merges": flow["merges"],
        "ap50": metrics["detection"]["ap50"],
        "MOTA": tracking["MOTA"],
        "IDF1": tracking["IDF1"],
        "HOTA": tracking["HOTA"],
        "centroid_rmse_px": metrics["physics"]["centroid_rmse_px"],
        **event_outputs(metrics["physics"].get("events") or {}),
    }


def event_outputs(events: dict) -> dict:
    """The event scores' counts (true, found, matched) of each kind, which pool over points."""
    return {f"{kind}_{n}": events.get(kind, {}).get(n) for kind in EVENT_KINDS for n in ("true", "found", "matched")}


def main(folder: str) -> int:
    watch_parent()
    folder = pathlib.Path(folder)
    hold_lock(folder)
    request = read_json(folder / REQUEST)
    if request is None:
        print(f"error: {folder / REQUEST} is missing or torn", file=sys.stderr)
        return 2
    if finished(request["config"], folder):
        return 0  # finished by an earlier attempt that outlived its worker for a moment
    from lbm.flowstats import summarize
    from lbm.simulate import checkpoint_path

    from ..run import main as pipeline

    t0 = time.perf_counter()
    print(f"python -m pipelines.{request['pipeline']} {' '.join(request['argv'])} --out {folder}", flush=True)
    rc = pipeline(request["pipeline"], request["argv"] + ["--out", str(folder), "--no-progress"])
    sys.stdout.flush()
    if rc != 0:
        return rc
    metrics = read_metrics(folder / "metrics.json")
    frames = folder / "frames.h5"
    flow = summarize(frames)
    if request["keep"] == "results":
        frames.unlink()
        for left in (checkpoint_path(frames), folder / "frames.h5.lock"):
            left.unlink(missing_ok=True)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    speed, sim = metrics["speed"], metrics["simulation"]
    record = {
        "name": request["name"],
        "varied": request["varied"],
        "config": request["config"],
        "status": "done",
        "error": "",
        "retryable": False,
        "host": socket.gethostname(),
        "arch": metrics["arch"]["lbm"],
        "command": f"python -m pipelines.{request['pipeline']} {' '.join(request['argv'])}",
        "outputs": outputs(metrics, flow),
        "flow": flow,
        "timings": {
            "wall_s": time.perf_counter() - t0,
            "cpu_s": usage.ru_utime + usage.ru_stime,
            "simulation_s": sim.get("wall_s"),
            "lbm_mlups": speed.get("lbm_mlups"),
            "detect_s": speed["detect_s"],
            "track_s": speed["embed_s"] + speed["tracker_s"],
            "peak_rss_mb": usage.ru_maxrss / 1024,
            "bytes_kept": sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()),
        },
    }
    with replaced_atomically(folder / RESULT) as tmp:
        tmp.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: python -m pipelines.sweep.child FOLDER (started by pipelines.sweep)", file=sys.stderr)
        raise SystemExit(2)
    raise SystemExit(main(sys.argv[1]))

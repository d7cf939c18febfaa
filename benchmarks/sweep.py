"""Sweep throughput: the same small sweep on 1 and on 2 LocalCluster workers, points per hour and scaling.

    python -m benchmarks.sweep [--points 4] [--frames 30] [--default-points] [--json]

Runs ``python -m pipelines.sweep`` (the real command, a real LocalCluster)
on a quick simple-channel sweep of ``--points`` points (``u_inlet`` varied),
once with 1 worker and once with 2, each point with 1 thread, after an
untimed one-point warm-up (Taichi's kernel cache, imports from disk). The
scaling efficiency is (points per hour with 2 workers) / (with 1); on 2
cores the ideal is 2. Each sweep runs into a fresh folder, so nothing is
reused.

``--default-points`` also runs one point of each default channel (850x250
simple, 950x500 tapered; ablations and video off, frames not kept) on one
worker with all cores, for the cost per point that BENCHMARKS.md scales to
a cluster: wall and CPU seconds, solver time and speed, peak memory, bytes
kept.

``--json`` prints one JSON object last: ``{"machine", "points", "frames",
"workers": {"1": {"wall_s", "points_per_hour"}, "2": {...}}, "scaling",
"per_point": {...}, "default_points": [...]}``.
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def sweep_file(folder: pathlib.Path, points: int, frames: int, pipeline="simple_channel", quick=True) -> pathlib.Path:
    speeds = [round(0.03 + 0.02 * k / max(1, points - 1), 4) for k in range(points)]
    text = (
        f'[sweep]\npipeline = "{pipeline}"\nquick = {str(quick).lower()}\nkeep = "results"\n'
        f"[fixed]\nvideo = false\nablations = false\n"
        + (f"frames = {frames}\n" if frames else "")
        + (f"[grid]\nu_inlet = {speeds}\n" if points > 1 else "[[point]]\nseed = 0\n")
    )
    path = folder / f"{pipeline}_{points}_{frames}_{quick}.toml"
    path.write_text(text)
    return path


def run_sweep(toml, out, *args) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "pipelines.sweep", str(toml), "--out", str(out), "--no-progress", *args],
        cwd=ROOT,
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def rows(out) -> list[dict]:
    with open(pathlib.Path(out) / "sweep.csv") as f:
        return list(csv.DictReader(f))


def mean(values) -> float:
    values = [float(v) for v in values if v not in ("", None)]
    return sum(values) / len(values) if values else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=4, help="points of the timed sweep (default 4)")
    ap.add_argument("--frames", type=int, default=30, help="frames per quick point (default 30)")
    ap.add_argument("--default-points", action="store_true", help="also one point of each default channel")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from lbtrack.resources import machine_name

    result = {"machine": machine_name(), "points": args.points, "frames": args.frames, "workers": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        run_sweep(sweep_file(tmp, 1, args.frames), tmp / "warm-up", "--workers", "1", "--threads", "1")
        toml = sweep_file(tmp, args.points, args.frames)
        for workers in (1, 2):
            wall = run_sweep(toml, tmp / f"w{workers}", "--workers", str(workers), "--threads", "1")
            done = [r for r in rows(tmp / f"w{workers}") if r["status"] == "done"]
            result["workers"][str(workers)] = {"wall_s": wall, "points_per_hour": len(done) / wall * 3600}
            print(f"{workers} worker(s): {len(done)} points in {wall:.1f} s, {len(done) / wall * 3600:.0f} points/h")
            if workers == 1:
                r = rows(tmp / "w1")
                result["per_point"] = {
                    k: mean(x[k] for x in r) for k in ("wall_s", "cpu_s", "simulation_s", "peak_rss_mb", "bytes_kept")
                }
        result["scaling"] = result["workers"]["2"]["points_per_hour"] / result["workers"]["1"]["points_per_hour"]
        print(f"scaling with 2 workers: {result['scaling']:.2f}x (ideal 2)")
        if args.default_points:
            result["default_points"] = []
            for pipeline in ("simple_channel", "tapered_channel"):
                out = tmp / f"default_{pipeline}"
                wall = run_sweep(sweep_file(tmp, 1, 0, pipeline, quick=False), out, "--workers", "1")
                (r,) = rows(out)
                entry = {"pipeline": pipeline, "sweep_wall_s": wall}
                entry |= {
                    k: float(r[k])
                    for k in ("wall_s", "cpu_s", "simulation_s", "lbm_mlups", "detect_s", "track_s", "peak_rss_mb")
                }
                entry |= {"bytes_kept": int(r["bytes_kept"]), "MOTA": float(r["MOTA"])}
                result["default_points"].append(entry)
                print(json.dumps(entry))
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()

"""benchmarks/gpu.sh in its CPU mode: every step of the device check runs, so the script is sound when a GPU comes."""

from __future__ import annotations

import csv
import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_gpu_script_cpu_mode_runs_every_step(tmp_path):
    env = dict(os.environ, OUT=str(tmp_path), PYTHON=sys.executable)
    r = subprocess.run(
        ["bash", "benchmarks/gpu.sh", "--cpu"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900
    )
    assert r.returncode == 0, r.stderr[-2000:]
    lbm = json.loads((tmp_path / "lbm_cpu.txt").read_text().strip().splitlines()[-1])
    assert {res["workload"] for res in lbm["results"]} >= {"simple", "tapered"}
    smoke = json.loads((tmp_path / "smoke.txt").read_text().strip().splitlines()[-1])  # after Taichi's banner
    assert smoke["arch"] == "cpu" and max(abs(d) for d in smoke["mass_drift"]) < 1e-4 and smoke["umax"] < 1e-2
    with open(tmp_path / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and all(row["status"] == "done" and row["arch"] == "cpu" for row in rows)
    # what a device call brings back from $OUT: at most 8 files (a run folder there would be lost)
    left = list(tmp_path.iterdir())
    assert len(left) <= 8 and all(f.is_file() for f in left), sorted(f.name for f in left)

"""The lbmpy speed peer: built, checked and timed alternately with the solver (``benchmarks.lbm --peer lbmpy``).

Runs lbmpy's generated C in its own venv (``make peer-venv``, which ``make test`` makes).
"""

import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PEER_PYTHON = ROOT / ".peer-venv" / "bin" / "python"


def test_the_lbmpy_peer_is_timed_alternately_and_reports_its_build():
    if not PEER_PYTHON.exists():
        pytest.fail("no .peer-venv: run `make peer-venv` (make test does)")
    cmd = [sys.executable, "-m", "benchmarks.lbm", "--peer", "lbmpy", "--workloads", "dense"]
    out = subprocess.run(
        [*cmd, "--repeats", "3", "--steps", "10", "--json"], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-2000:]
    (r,) = json.loads(out.stdout.strip().splitlines()[-1])["results"]
    assert r["peer"] == "lbmpy-allen-cahn" and r["peer_mlups"] > 0 and r["mlups"] > 0
    assert r["ratio_to_peer"] == pytest.approx(r["mlups"] / r["peer_mlups"], rel=0.5)
    assert r["ratio_range"][0] <= r["ratio_to_peer"] <= r["ratio_range"][1]
    kept = [b for b in r["peer_builds_tried"] if b["sane"]]
    assert r["peer_build"] in [{k: b[k] for k in ("dtype", "simd", "threads")} for b in kept]
    assert max(b["mlups"] for b in kept) == pytest.approx(
        next(b["mlups"] for b in kept if {k: b[k] for k in ("dtype", "simd", "threads")} == r["peer_build"])
    )


def test_a_missing_peer_venv_is_one_line_naming_the_make_target(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.lbm", "--peer", "lbmpy", "--peer-python", str(tmp_path / "none" / "python")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0 and "make peer-venv" in out.stderr.strip().splitlines()[-1]

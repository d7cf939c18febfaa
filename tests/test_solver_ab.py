"""benchmarks.solver_ab compares two checkouts' solver steps; it refuses when the two do not step with
the same kernel (a native build that fails falls back to the Taichi kernels, ~10x slower, which would
read as a 0.1x change)."""

import json
import pathlib
import shutil
import subprocess
import sys

import pytest

from lbm import native_build

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_a_checkout_whose_native_build_fails_is_refused(tmp_path):
    if native_build.load() is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    other = tmp_path / "other"
    shutil.copytree(ROOT / "lbm", other / "lbm", ignore=shutil.ignore_patterns("__pycache__"))
    source = other / "lbm" / "native_step.c"
    source.write_text(source.read_text() + "\n#error broken on purpose\n")
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.solver_ab", "--other", str(other), "--workloads", "dense"]
        + ["--repeats", "1", "--steps", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2, done.stdout[-2000:] + done.stderr[-2000:]
    assert "this checkout steps with the native kernel, the other with taichi" in done.stderr
    assert "MLUPS" not in done.stdout


def test_warm_starts_both_from_the_same_later_state():
    """--warm N: both solvers start from this checkout's state after N steps; a checkout against itself
    then ends with the same populations."""
    if native_build.load() is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.solver_ab", "--other", str(ROOT), "--workloads", "simple"]
        + ["--repeats", "1", "--steps", "2", "--warm", "40", "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    (row,) = json.loads(done.stdout.strip().splitlines()[-1])["results"]
    assert row["warm"] == 40 and row["steps"] == 40 + 20 + 2 and row["identical"]


@pytest.mark.parametrize(
    "command", [["benchmarks.solver_ab", "--other", str(ROOT)], ["benchmarks.lbm"]], ids=["solver_ab", "lbm"]
)
def test_a_negative_warm_is_refused_before_anything_runs(command):
    done = subprocess.run(
        [sys.executable, "-m", *command, "--warm", "-3"], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2 and "--warm: -3 is not >= 0" in done.stderr

"""Parameter sweeps on real Dask clusters: LocalCluster, an external scheduler with two workers, killed
workers, a killed client and failing points. No mocks: every sweep is the real command in a subprocess."""

from __future__ import annotations

import csv
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import psutil
import pyarrow.parquet as pq
import pytest

from lbm.flowstats import summarize
from pipelines.sweep.child import outputs
from pipelines.sweep.config import SweepError, load_sweep

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "sweep_quick.toml"
BIN = pathlib.Path(sys.executable).parent


def sweep_command(toml, out, *extra):
    return [sys.executable, "-m", "pipelines.sweep", str(toml), "--out", str(out), "--no-progress", *extra]


def run_sweep(toml, out, *extra, env=None, timeout=600):
    return subprocess.run(
        sweep_command(toml, out, *extra), cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env
    )


def read_rows(out) -> dict:
    with open(out / "sweep.csv") as f:
        return {r["point"]: r for r in csv.DictReader(f)}


def recorded_outputs(out) -> dict:
    return {p.name: json.loads((p / "result.json").read_text())["outputs"] for p in (out / "points").iterdir()}


def attempts_in_log(folder) -> int:
    return (folder / "log.txt").read_text().count("--- attempt")


def wait_for(condition, timeout=300, what="condition"):
    t0 = time.time()
    while not condition():
        if time.time() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.2)


def children_running(root_pid: int) -> list:
    """The sweep's point child processes (pipelines.sweep.child) under ``root_pid``."""
    try:
        procs = psutil.Process(root_pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    out = []
    for p in procs:
        try:
            if "pipelines.sweep.child" in " ".join(p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


@pytest.fixture(scope="module")
def one_by_one(tmp_path_factory) -> dict:
    """The example's points, each run alone by the plain pipeline command (no Dask; two at a time, one thread
    each, as the sweep runs them): name -> outputs."""
    sweep = load_sweep(EXAMPLE)
    base = tmp_path_factory.mktemp("one_by_one")
    env = dict(os.environ, LBTRACK_CPU_THREADS="1", OMP_NUM_THREADS="1")
    procs = []
    for point in sweep.points:
        out = base / point.name
        argv = point.argv() + ["--arch", "auto", "--threads", "1", "--out", str(out), "--no-progress"]
        if len(procs) == 2:
            assert procs.pop(0).wait(300) == 0
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", f"pipelines.{point.pipeline}", *argv],
                cwd=ROOT,
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
    assert all(p.wait(300) == 0 for p in procs)
    result = {}
    for point in sweep.points:
        out = base / point.name
        metrics = json.loads((out / "metrics.json").read_text())
        result[point.name] = json.loads(json.dumps(outputs(metrics, summarize(out / "frames.h5"))))
    return result


# ------------------------------------------------------------------------------------------ the file
def write(tmp_path, text) -> pathlib.Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


HEAD = '[sweep]\npipeline = "simple_channel"\nquick = true\n'


@pytest.mark.parametrize(
    "text, key",
    [
        ('[sweep]\npipeline = "pipe"\n[grid]\nseed = [1]\n', "pipeline"),
        (HEAD + "[grid]\nu_inlt = [0.1]\n", "u_inlt"),
        (HEAD + '[grid]\nu_inlet = ["fast"]\n', "u_inlet"),
        (HEAD + "[grid]\nframes = [2.5]\n", "frames"),
        (HEAD + "[grid]\nseed = 3\n", "seed"),
        (HEAD + "[grid]\nseed = []\n", "seed"),
        (HEAD + "[fixed]\nseed = 1\n[grid]\nseed = [1, 2]\n", "seed"),
        (HEAD + "[fixed]\nembedder = 1\n[grid]\nseed = [1]\n", "embedder"),
        (HEAD + "[fixed]\nconf = 1.5\n[grid]\nseed = [1]\n", "conf"),
        (HEAD + '[fixed]\nweights = "missing.pt"\n[grid]\nseed = [1]\n', "weights"),
        (HEAD + 'keep = "some"\n[grid]\nseed = [1]\n', "keep"),
        (HEAD + "[grids]\nseed = [1]\n", "grids"),
        (HEAD, "nothing to run"),
        (HEAD + "[grid]\nseed = [1, 1]\n", "same point"),
        (HEAD + "[grid\nseed = [1]\n", "not valid TOML"),
        (HEAD + "[[point]]\ntaper_length = 100\n", "taper_length"),  # a tapered field in the simple channel
    ],
)
def test_bad_sweep_files_are_refused_naming_the_key(tmp_path, text, key):
    with pytest.raises(SweepError, match=key):
        load_sweep(write(tmp_path, text))


@pytest.mark.parametrize(
    "text, key", [("[sweep]\npipeline = 3\n", "pipeline"), (HEAD + "[grid]\nu_inlt = [0.1]\n", "u_inlt")]
)
def test_the_command_refuses_a_bad_file_in_one_line_and_runs_nothing(tmp_path, text, key):
    result = run_sweep(write(tmp_path, text), tmp_path / "out", timeout=60)
    assert result.returncode == 2 and key in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "points").exists()


def test_grid_and_points_make_named_points_with_typed_values(tmp_path):
    sweep = load_sweep(
        write(
            tmp_path,
            HEAD + "[fixed]\nframes = 12\n[grid]\nu_inlet = [0.03, 0.05]\nA = [0.04]\n"
            "[[point]]\nu_inlet = 0.02\nseed = 7\n",
        )
    )
    assert [p.name for p in sweep.points] == ["u_inlet-0.03_A-0.04", "u_inlet-0.05_A-0.04", "u_inlet-0.02_seed-7"]
    assert sweep.varied_keys == ["u_inlet", "A", "seed"]
    p = sweep.points[2]
    assert p.scenario == {"frames": 12, "u_inlet": 0.02, "seed": 7} and isinstance(p.scenario["seed"], int)
    assert "--set" in p.argv() and "seed=7" in p.argv() and "--no-video" in p.argv()


def test_the_seeds_example_runs_the_default_tapered_channel_over_five_packings():
    sweep = load_sweep(ROOT / "examples" / "sweep_tapered_seeds.toml")
    assert sweep.varied_keys == ["seed"] and [p.scenario["seed"] for p in sweep.points] == [0, 1, 2, 3, 4]
    assert {p.pipeline for p in sweep.points} == {"tapered_channel"} and "--quick" not in sweep.points[0].argv()


# ------------------------------------------------------------------------------------------ clusters
def test_local_cluster_sweep_equals_the_points_run_one_by_one(tmp_path, one_by_one):
    out = tmp_path / "sweep"
    result = run_sweep(EXAMPLE, out, "--workers", "2")
    assert result.returncode == 0, result.stderr
    assert "dashboard http" in result.stdout and "2 workers x 1 thread per point" in result.stdout
    rows = read_rows(out)
    assert sorted(rows) == sorted(one_by_one) and len(rows) == 4
    assert all(r["status"] == "done" and r["error"] == "" for r in rows.values())
    assert recorded_outputs(out) == one_by_one
    for name, r in rows.items():  # the table carries the same numbers
        assert float(r["MOTA"]) == pytest.approx(one_by_one[name]["MOTA"], rel=1e-12)
        assert (out / "points" / name / "report.html").exists() and not (out / "points" / name / "frames.h5").exists()
    table = pq.read_table(out / "sweep.parquet").to_pydict()
    assert table["point"] == list(rows) and table["u_inlet"] == [0.03, 0.03, 0.05, 0.05]
    assert table["IDF1"] == [one_by_one[n]["IDF1"] for n in table["point"]]
    html = (out / "report.html").read_text()
    assert "Outputs against u_inlet" in html and "Outputs against seed" in html and "data:image/png;base64" in html
    # the event counts pool over the points: the report's births are the table's, summed
    births = sum(int(r["birth_true"]) for r in rows.values())
    assert births > 0 and f"<td>birth</td><td>{births}</td>" in html.replace(" ", "")

    again = run_sweep(EXAMPLE, out)  # finished: nothing to redo
    assert again.returncode == 0 and "4 already done, 0 to run" in again.stdout
    assert all(attempts_in_log(out / "points" / n) == 1 for n in rows)


def test_sweep_on_an_external_scheduler_survives_a_killed_worker(tmp_path, one_by_one):
    """`dask scheduler` and two `dask worker` processes started here; one worker is killed mid-point."""
    scheduler_file = tmp_path / "scheduler.json"
    procs = [
        subprocess.Popen(
            [BIN / "dask", "scheduler", "--scheduler-file", scheduler_file, "--port", "0", "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        wait_for(scheduler_file.exists, 60, "the scheduler file")
        for k in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        BIN / "dask",
                        "worker",
                        "--scheduler-file",
                        scheduler_file,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--name",
                        f"w{k}",
                        "--memory-limit",
                        "0",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    env=dict(os.environ, LBTRACK_CPU_THREADS="1"),
                    cwd=tmp_path,
                )
            )
        address = json.loads(scheduler_file.read_text())["address"]
        out = tmp_path / "sweep"
        sweep = subprocess.Popen(
            sweep_command(EXAMPLE, out, "--scheduler", address),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        victim = procs[1]
        simulating = []

        def a_point_simulating_on_the_victim():
            # its frames file there and no detections yet: seconds before the point could end (a fixed
            # wait after the point started let a fast point reach its end, where the orphan's last
            # write may still land before the watchdog ends it)
            for c in children_running(victim.pid):
                folder = pathlib.Path(c.cmdline()[-1])
                frames = (folder / "frames.h5").exists() or (folder / "frames.h5.partial").exists()
                if frames and not (folder / "detections.csv").exists():
                    simulating[:] = [c, folder]
                    return True
            return False

        wait_for(a_point_simulating_on_the_victim, 300, "a point simulating on a worker")
        child, folder = simulating
        victim.kill()  # the worker, without a nanny to restart it: gone for good
        stdout, stderr = sweep.communicate(timeout=600)
        assert sweep.returncode == 0, stderr
        assert f"dask: {address}" in stdout
        assert attempts_in_log(folder) == 2  # its point started again on the other worker
        wait_for(lambda: not child.is_running() or child.status() == psutil.STATUS_ZOMBIE, 10, "the orphan to end")
        assert recorded_outputs(out) == one_by_one
        threads = {json.loads((out / "points" / n / "point.json").read_text())["argv"][-1] for n in one_by_one}
        assert threads == {"1"}  # the workers' LBTRACK_CPU_THREADS reached the points
    finally:
        for p in procs[::-1]:
            p.terminate()
            p.wait(30)


def test_a_killed_client_rerun_finishes_without_redoing_finished_points(tmp_path, one_by_one):
    out = tmp_path / "sweep"
    sweep = subprocess.Popen(
        sweep_command(EXAMPLE, out, "--workers", "1", "--threads", "1"),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    results = lambda: list((out / "points").glob("*/result.json")) if (out / "points").exists() else []  # noqa: E731
    wait_for(lambda: len(results()) >= 1, 300, "a finished point")
    wait_for(lambda: len(children_running(sweep.pid)) >= 1 and len(results()) < 4, 60, "the next point")
    orphans = psutil.Process(sweep.pid).children(recursive=True)
    os.kill(sweep.pid, signal.SIGKILL)
    sweep.wait(30)
    # the LocalCluster's workers and their points go with the client
    wait_for(
        lambda: not any(p.is_running() and p.status() != psutil.STATUS_ZOMBIE for p in orphans), 30, "the cluster to go"
    )
    first = {p.parent.name: p.stat().st_mtime_ns for p in results()}
    assert len(first) < 4
    rerun = run_sweep(EXAMPLE, out, "--workers", "2")
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(first)} already done" in rerun.stdout
    assert {p.parent.name: p.stat().st_mtime_ns for p in results() if p.parent.name in first} == first
    assert all(attempts_in_log(out / "points" / n) == 1 for n in first)
    assert recorded_outputs(out) == one_by_one


def test_failing_points_are_recorded_retried_once_and_resumed(tmp_path):
    """A point with a bad parameter fails at once (not retried); a point whose process is killed at its 2nd
    checkpoint every time is retried once, recorded, and finished by a rerun from its checkpoint."""
    toml = write(
        tmp_path,
        HEAD + "[fixed]\nframes = 24\nvideo = false\nablations = false\n[[point]]\nu_inlet = -0.01\n"
        "[[point]]\nseed = 5\n",
    )
    out = tmp_path / "sweep"
    result = run_sweep(toml, out, "--workers", "2", env=dict(os.environ, LBTRACK_KILL_AT="staged:2"))
    assert result.returncode == 1  # failed points: the sweep says so
    rows = read_rows(out)
    bad, crash = rows["u_inlet--0.01"], rows["seed-5"]
    assert bad["status"] == "failed" and "u_inlet" in bad["error"] and bad["attempts"] == "1"  # not retried
    assert crash["status"] == "failed" and crash["attempts"] == "2" and "SIGKILL" in crash["error"]
    assert "Failed points" in (out / "report.html").read_text()
    # rerun without the fault: the bad point fails again, the other resumes from its checkpoint and finishes
    result = run_sweep(toml, out, "--workers", "2")
    assert result.returncode == 1
    rows = read_rows(out)
    assert rows["u_inlet--0.01"]["status"] == "failed" and rows["seed-5"]["status"] == "done"
    assert float(rows["seed-5"]["MOTA"]) > 0
    assert "resumed at frame" in (out / "points" / "seed-5" / "log.txt").read_text()


def test_another_sweep_in_the_same_folder_is_refused(tmp_path):
    toml = write(tmp_path, HEAD + "[fixed]\nframes = 12\n[[point]]\nseed = 1\n")
    out = tmp_path / "sweep"
    (out / "points" / "seed-1").mkdir(parents=True)
    (out / "points" / "seed-1" / "point.json").write_text(json.dumps({"config": {"other": 1}}))
    result = run_sweep(toml, out, timeout=60)
    assert result.returncode == 2 and "other settings" in result.stderr
    assert json.loads((out / "points" / "seed-1" / "point.json").read_text()) == {"config": {"other": 1}}


@pytest.mark.parametrize("system, gpus, expect", [("slurm", 0, "--nworkers 8"), ("pbs", 1, "ngpus=1")])
def test_jobqueue_recipe_writes_a_job_script(system, gpus, expect):
    """examples/jobqueue_cluster.py with dask-jobqueue (a dev dependency): the job script it would submit."""
    r = subprocess.run(
        [
            sys.executable,
            "examples/jobqueue_cluster.py",
            system,
            "--cores",
            "8",
            "--memory",
            "32GB",
            "--gpus-per-job",
            str(gpus),
            "--prologue",
            "source /opt/lbtrack/.venv/bin/activate",
            "--dry-run",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    script = r.stdout
    assert expect in script and "source /opt/lbtrack/.venv/bin/activate" in script
    assert f"export LBTRACK_CPU_THREADS={8 if gpus else 1}" in script and "--nthreads 1" in script

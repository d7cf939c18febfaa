"""One sweep point as a Dask task: the pipeline in a child process, and the point's record.

The task runs ``python -m pipelines.sweep.child FOLDER`` rather than the
pipeline in the worker itself: each point gets its own Taichi runtime and
thread pools (sized by ``LBTRACK_CPU_THREADS``), a crash or a blow-up kills
the child and not the worker, and the child's watchdog ends it when the
worker dies, so a rescheduled point never runs twice at once.

Files in the point's folder: ``point.json`` (what to run), ``log.txt`` (the
child's output), ``result.json`` (written last: the point is finished when
it says ``done``), and the run folder's own files (``../../DESIGN.md``).
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

from lbtrack.resources import CPU_THREADS_ENV, cpu_threads

from ..atomic import replaced_atomically
from .config import Point

REQUEST = "point.json"
RESULT = "result.json"
LOG = "log.txt"
# the pipeline's exit code for a refusal it would repeat (bad parameters, instability, disk full)
DETERMINISTIC_EXIT = 2
THREAD_VARIABLES = (CPU_THREADS_ENV, "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def read_json(path: pathlib.Path) -> dict | None:
    """The JSON object in ``path``, or None if it is missing or torn."""
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def finished(config: dict, folder: pathlib.Path) -> dict | None:
    """The ``done`` record in ``folder`` if it finished the point of ``config`` (Point.config()), else None."""
    record = read_json(folder / RESULT)
    if record and record.get("status") == "done" and record.get("config") == jsonable(config):
        return record
    return None


def jsonable(value):
    """``value`` as it reads back from JSON (tuples as lists, keys as strings)."""
    return json.loads(json.dumps(value))


def write_request(point: Point, folder: pathlib.Path, arch: str, threads: int | None) -> None:
    request = {
        "name": point.name,
        "varied": point.varied,
        "config": point.config(),
        "keep": point.keep,
        "pipeline": point.pipeline,
        "argv": point.argv() + ["--arch", arch] + (["--threads", str(threads)] if threads else []),
    }
    with replaced_atomically(folder / REQUEST) as tmp:
        tmp.write_text(json.dumps(request, indent=1) + "\n")


def run_point(point: Point, folder: str, arch: str = "auto", threads: int | None = None, attempt: int = 1) -> dict:
    """Run ``point`` into ``folder`` (on a worker); its record: ``status`` done or failed, ``error``,
    ``retryable``, ``outputs``, ``timings``, ``host``, ``attempt``.

    ``threads``: CPU threads of the child's solver, torch and ONNX Runtime (None: the worker's
    ``LBTRACK_CPU_THREADS``, else all cores).
    """
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    done = finished(point.config(), folder)
    if done:
        return done
    threads = threads or cpu_threads()
    write_request(point, folder, arch, threads)
    env = dict(os.environ)
    if threads:
        env.update({k: str(threads) for k in THREAD_VARIABLES})
    t0 = time.perf_counter()
    with open(folder / LOG, "ab") as log:
        log.write(f"--- attempt {attempt} on {socket.gethostname()}\n".encode())
        log.flush()
        rc = subprocess.run(
            [sys.executable, "-m", "pipelines.sweep.child", str(folder)],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
        ).returncode
    record = finished(point.config(), folder)
    if record is not None:
        return record | {"attempt": attempt}
    error = _error_line(folder / LOG, rc)
    record = {
        "name": point.name,
        "varied": point.varied,
        "config": point.config(),
        "status": "failed",
        "error": error,
        "retryable": rc != DETERMINISTIC_EXIT,
        "attempt": attempt,
        "host": socket.gethostname(),
        "outputs": {},
        "timings": {"wall_s": time.perf_counter() - t0},
    }
    with replaced_atomically(folder / RESULT) as tmp:
        tmp.write_text(json.dumps(record, indent=1) + "\n")
    return record


def failed_record(point: Point, error: str, attempt: int, retryable: bool = True) -> dict:
    """The record of a point whose task never returned (its worker lost, the scheduler gone)."""
    return {
        "name": point.name,
        "varied": point.varied,
        "config": point.config(),
        "status": "failed",
        "error": error,
        "retryable": retryable,
        "attempt": attempt,
        "host": None,
        "outputs": {},
        "timings": {},
    }


def _error_line(log: pathlib.Path, rc: int) -> str:
    """The child's own one-line error of this attempt, else how it ended."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        lines = []
    start = max((i for i, line in enumerate(lines) if line.startswith("--- attempt")), default=0)
    errors = [line for line in lines[start:] if line.startswith("error:")]
    if errors:
        return errors[-1][len("error:") :].strip()
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    tail = [line for line in lines[start + 1 :] if line.strip()]
    return f"exit code {rc}" + (f": {tail[-1].strip()}" if tail else "")

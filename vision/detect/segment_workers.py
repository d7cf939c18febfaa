"""Worker processes for the classical segmentation: a batch of frames segmented on several cores.

The segmentation's per-component tests are Python, and threads running
them take turns on the GIL (BENCHMARKS.md: 8 frames of a packed monolayer
took as long in two threads as in one). A multiprocessing pool would run
them in parallel, but its workers re-import the caller's ``__main__``,
which runs a user's unguarded script or breaks in a notebook; these
workers are ``python -m vision.detect.segment_workers`` processes of their
own instead, which import nothing of the caller. Each reads pickled
``(detector, frame)`` jobs from its stdin and writes each frame's boxes
to its stdout, until its stdin closes.

:func:`segment_batch` hands a batch round-robin to the process's workers
(started on first use, as many as asked, kept for the process's lifetime)
and returns the boxes in the frames' order; it returns None where no worker
can be had (the caller then segments the frames itself).
"""

from __future__ import annotations

import atexit
import os
import pathlib
import pickle
import subprocess
import sys
import threading

_WORKERS: list = []  # the live worker processes
_LOCK = threading.Lock()  # one batch at a time through the workers


def _started(n: int) -> list:
    """``n`` live workers (started, or restarted where one died)."""
    global _WORKERS
    _WORKERS = [w for w in _WORKERS if w.poll() is None]
    while len(_WORKERS) > n:
        _stop(_WORKERS.pop())
    # the worker imports this package from where this process found it
    root = str(pathlib.Path(__file__).resolve().parents[2])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))
    while len(_WORKERS) < n:
        _WORKERS.append(
            subprocess.Popen(
                [sys.executable, "-m", "vision.detect.segment_workers"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                env=env,
            )
        )
    return _WORKERS


def _stop(worker) -> None:
    try:
        worker.stdin.close()
        worker.wait(timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        worker.kill()


@atexit.register
def close_workers() -> None:
    """Stop the workers (at exit, or to free their memory)."""
    while _WORKERS:
        _stop(_WORKERS.pop())


def segment_batch(detector, frames: list, n_workers: int):
    """[boxes of each frame] by ``detector.one`` in ``n_workers`` worker processes, or None if they fail."""
    with _LOCK:
        try:
            workers = _started(n_workers)
        except OSError:
            return None
        out: list = [None] * len(frames)
        failed = []

        def feed(w, worker):
            try:
                for k in range(w, len(frames), len(workers)):
                    pickle.dump((detector, frames[k]), worker.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                    worker.stdin.flush()
                    out[k] = pickle.load(worker.stdout)
            except (OSError, EOFError, pickle.UnpicklingError):
                failed.append(w)

        threads = [threading.Thread(target=feed, args=(w, worker)) for w, worker in enumerate(workers)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        if failed:
            close_workers()
            return None
        return out


def _serve() -> None:
    """The worker's loop: jobs from stdin, boxes to stdout."""
    import cv2

    cv2.setNumThreads(1)  # the workers are the parallelism
    stdin = sys.stdin.buffer
    stdout = os.fdopen(os.dup(1), "wb")  # the results' channel; anything printed goes to stderr instead
    os.dup2(2, 1)
    while True:
        try:
            detector, frame = pickle.load(stdin)
        except EOFError:
            return
        pickle.dump(detector.one(frame), stdout, protocol=pickle.HIGHEST_PROTOCOL)
        stdout.flush()


if __name__ == "__main__":
    _serve()

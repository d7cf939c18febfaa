"""Where a sweep's points run: a LocalCluster sized to this machine, or an existing Dask scheduler.

Cores are shared out once: every worker runs one point at a time (one Dask
thread), and each point's child process gets ``threads`` CPU threads for
Taichi, torch and ONNX Runtime together (``LBTRACK_CPU_THREADS``), so that
``workers x threads <= cores`` and nothing oversubscribes. Points are
independent, so on a CPU more workers of one thread each beat fewer workers
of more threads (no thread synchronisation, and the detector and tracker
scale badly with threads: BENCHMARKS.md); memory caps the worker count.
"""

from __future__ import annotations

import dataclasses
import os

from lbtrack.resources import available_memory

# Peak resident memory of one point's child process (torch, ONNX Runtime, Taichi, the frames),
# measured (result.json's peak_rss_mb, BENCHMARKS.md): 0.76 GB for a quick simple point, 0.79 GB
# for a default simple point, 1.09 GB for a default tapered point; the plan leaves about 2x headroom.
POINT_MEMORY = {True: 1.5e9, False: 2.5e9}  # quick or not -> bytes


def usable_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@dataclasses.dataclass(frozen=True)
class Plan:
    workers: int
    threads: int  # CPU threads per point
    why: str


def plan_local(workers: int | None, threads: int | None, quick: bool, cores: int | None = None) -> Plan:
    """Workers and threads per point for a LocalCluster on this machine."""
    cores = cores or usable_cores()
    if threads is None:
        threads = max(1, cores // workers) if workers else 1
    fit = max(1, int(available_memory() // POINT_MEMORY[quick]))
    why = f"{cores} cores"
    if workers is None:
        workers = max(1, cores // threads)
        if workers > fit:
            why += f", memory for {fit} points at once"
            workers = fit
    plural = lambda n, word: f"{n} {word}{'s' if n > 1 else ''}"  # noqa: E731
    return Plan(workers, threads, f"{plural(workers, 'worker')} x {plural(threads, 'thread')} per point ({why})")


def start_client(scheduler: str | None, plan: Plan | None):
    """(client, cluster or None): a new LocalCluster per ``plan``, or a client of ``scheduler``."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        return client, None
    cluster = LocalCluster(
        n_workers=plan.workers,
        threads_per_worker=1,  # one point at a time per worker: the point's child does the computing
        processes=True,
        memory_limit=0,  # the points run in child processes, which the nanny does not account for
        dashboard_address=":8787",
        silence_logs=40,
    )
    return Client(cluster), cluster

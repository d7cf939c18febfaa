"""``python -m pipelines.sweep SWEEP.toml --out DIR``: every point of a sweep through the whole pipeline.

DIR holds ``points/<name>/`` (one run folder per point, ``pipelines.run``),
``sweep.csv``, ``sweep.parquet`` and ``report.html``. The tables are
rewritten as each point finishes, so a killed sweep leaves the rows of its
finished points; run the same command again and it skips them, resumes
interrupted simulations from their checkpoints and runs the rest. A point
that fails is recorded with its error; one that failed for a reason that
may not repeat (its worker lost, a crash) is retried once; the others go on.
"""

from __future__ import annotations

import datetime
import os
import pathlib
import sys
import time
import uuid

from lbm.backend import ARCHES
from lbtrack.cli_parser import CommandParser, positive_int

from .cluster import plan_local, start_client
from .config import SweepError, load_sweep
from .point import REQUEST, failed_record, finished, jsonable, read_json, run_point
from .report import write_report
from .results import write_tables

MAX_ATTEMPTS = 2  # a retryable failure is tried once more


def parser() -> CommandParser:
    p = CommandParser(
        prog="python -m pipelines.sweep",
        description="Run a parameter sweep (SWEEP.toml) on Dask: each point simulated, detected, tracked, "
        "validated and reported in its own run folder; results in DIR/sweep.csv, DIR/sweep.parquet and "
        "DIR/report.html. Rerun the same command to finish an interrupted sweep.",
        epilog="examples/sweep_quick.toml is a 4-point example; docs/SWEEPS.md has the file format and the "
        "cluster recipes (SLURM, PBS).",
    )
    p.add_argument("sweep", metavar="SWEEP.toml", help="the sweep: base scenario, what to vary, what to keep")
    p.add_argument("--out", required=True, metavar="DIR", help="the sweep's folder (created; reused to resume)")
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="submit to this Dask scheduler (default: a LocalCluster on this machine)",
    )
    p.add_argument(
        "--workers", type=positive_int, help="LocalCluster workers (default: cores / --threads, capped by memory)"
    )
    p.add_argument(
        "--threads",
        type=positive_int,
        help="CPU threads per point for the solver, torch and ONNX "
        "Runtime (default: cores / workers on a LocalCluster; the worker's LBTRACK_CPU_THREADS, else "
        "all its cores, with --scheduler)",
    )
    p.add_argument(
        "--arch",
        choices=ARCHES,
        default="auto",
        help="the solver's arch on the workers (default auto: cuda where a worker has a GPU, else the CPU)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    out = pathlib.Path(args.out)
    try:
        sweep = load_sweep(args.sweep)
        out.mkdir(parents=True, exist_ok=True)
        lock = _hold_sweep_lock(out)
        _refuse_other_sweep(sweep, out)
    except (SweepError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        return _run(sweep, args, out)
    except KeyboardInterrupt:
        print(
            f"\ninterrupted; finished points are kept in {out}: run the same command again to continue", file=sys.stderr
        )
        return 130
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        os.close(lock)


def _run(sweep, args, out: pathlib.Path) -> int:
    from distributed import as_completed
    from tqdm import tqdm

    folders = {p.name: out / "points" / p.name for p in sweep.points}
    records = {p.name: finished(p.config(), folders[p.name]) for p in sweep.points}
    todo = [p for p in sweep.points if records[p.name] is None]
    plan = None if args.scheduler else plan_local(args.workers, args.threads, sweep.quick)
    threads = args.threads or (plan.threads if plan else None)
    notes = [
        f"SWEEP file {sweep.path}; pipeline {sweep.pipeline}{' (quick)' if sweep.quick else ''}; keep {sweep.keep}"
    ]
    print(
        f"sweep: {len(sweep.points)} points of {sweep.pipeline}{' (quick)' if sweep.quick else ''}, "
        f"{len(sweep.points) - len(todo)} already done, {len(todo)} to run"
    )
    t0 = time.perf_counter()
    if todo:
        client, cluster = start_client(args.scheduler, plan)
        try:
            where = args.scheduler or f"a LocalCluster of {plan.why}"
            workers = len(client.nthreads())
            print(f"dask: {where}; {workers} workers; dashboard {client.dashboard_link}")
            notes.append(f"ran on {where} ({workers} workers at the start)")
            token = uuid.uuid4().hex[:8]

            def submit(point, attempt):
                return client.submit(
                    run_point,
                    point,
                    str(folders[point.name]),
                    args.arch,
                    threads,
                    attempt,
                    key=f"point-{point.name}-{attempt}-{token}",
                    pure=False,
                    retries=0,
                )

            pending = {}
            for point in todo:
                pending[submit(point, 1)] = (point, 1)
            bar = tqdm(
                total=len(sweep.points),
                initial=len(sweep.points) - len(todo),
                unit="point",
                disable=args.no_progress,
                desc="sweep",
            )
            completed = as_completed(list(pending))
            for future in completed:
                point, attempt = pending.pop(future)
                try:
                    record = future.result()
                except Exception as exc:  # the task never returned: its worker lost, the scheduler gone
                    record = failed_record(point, f"{type(exc).__name__}: {exc}", attempt)
                future.release()
                if record["status"] != "done" and record["retryable"] and attempt < MAX_ATTEMPTS:
                    retry = submit(point, attempt + 1)
                    pending[retry] = (point, attempt + 1)
                    completed.add(retry)
                    continue
                records[point.name] = record
                bar.update()
                if record["status"] != "done":
                    bar.write(f"point {point.name} failed: {record['error']}")
                _write_tables(sweep, out, records)
            bar.close()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elapsed = time.perf_counter() - t0
    rows = _write_tables(sweep, out, records)
    if todo:
        notes.append(
            f"this run: {len(todo)} points in {elapsed:.0f} s wall ({len(todo) / elapsed * 3600:.0f} points per hour)"
        )
    notes.append(f"written {datetime.datetime.now().isoformat(timespec='seconds')}")
    write_report(out / "report.html", sweep.path.stem, rows, sweep.varied_keys, notes)
    failed = [r for r in rows if r["status"] != "done"]
    print(
        f"sweep: {len(rows) - len(failed)} done, {len(failed)} failed; {out / 'sweep.csv'}, "
        f"{out / 'sweep.parquet'}, {out / 'report.html'}"
    )
    return 1 if failed else 0


def _write_tables(sweep, out, records):
    return write_tables(out, sweep.varied_keys, [records[p.name] for p in sweep.points if records[p.name]])


def _hold_sweep_lock(out: pathlib.Path) -> int:
    """Hold DIR/sweep.lock (an advisory OS lock, gone with the process); ValueError if a sweep holds it."""
    from lbm.framefile import lock_exclusive  # the frames file's non-blocking advisory lock, on every OS

    fd = os.open(out / "sweep.lock", os.O_CREAT | os.O_RDWR, 0o644)
    try:
        lock_exclusive(fd)
    except OSError:
        os.close(fd)
        raise ValueError(f"{out}: another sweep is running in this folder (sweep.lock is held)") from None
    return fd


def _refuse_other_sweep(sweep, out: pathlib.Path) -> None:
    """ValueError if a point folder in DIR was made for other settings than this file gives it."""
    for p in sweep.points:
        request = read_json(out / "points" / p.name / REQUEST)
        if request is not None and request.get("config") != jsonable(p.config()):
            raise ValueError(
                f"{out / 'points' / p.name} was made with other settings than {sweep.path} gives it "
                "(a changed [sweep] or [fixed]): use another --out, or delete that folder"
            )

"""Start a SLURM or PBS Dask cluster for ``pipelines.sweep`` with dask-jobqueue, and keep it up.

    python examples/jobqueue_cluster.py slurm --jobs 10 --cores 32 --memory 128GB --walltime 04:00:00 \\
        --prologue "source /path/to/lbtrack/.venv/bin/activate" &
    python -m pipelines.sweep SWEEP.toml --out /shared/study --scheduler "$(cat scheduler_address.txt)"

CPU jobs run one Dask worker per core, each one point at a time with one
thread (LBTRACK_CPU_THREADS=1). With ``--gpus-per-job 1`` each job runs one
worker (one point at a time on its GPU) whose point uses all the job's
cores for the detector and tracker. ``--dry-run`` prints the job script and
exits. Needs ``pip install dask-jobqueue`` (not a dependency of lbtrack).
"""

from __future__ import annotations

import argparse
import pathlib
import time


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("system", choices=("slurm", "pbs"))
    p.add_argument("--jobs", type=int, default=1, help="batch jobs (nodes) to start (default 1)")
    p.add_argument("--cores", type=int, required=True, help="cores per job")
    p.add_argument("--memory", required=True, help="memory per job, e.g. 128GB")
    p.add_argument("--walltime", default="04:00:00", help="per job (default 04:00:00)")
    p.add_argument("--queue", help="partition (SLURM) or queue (PBS)")
    p.add_argument("--account", help="account or project to charge")
    p.add_argument("--gpus-per-job", type=int, default=0, help="GPUs per job (0: CPU jobs)")
    p.add_argument("--prologue", action="append", default=[], help="shell line run before the worker (repeatable)")
    p.add_argument("--address-file", default="scheduler_address.txt", help="where to write the scheduler address")
    p.add_argument("--dry-run", action="store_true", help="print the job script and exit")
    return p


def make_cluster(args):
    from dask_jobqueue import PBSCluster, SLURMCluster

    gpu = args.gpus_per_job > 0
    threads = args.cores if gpu else 1  # CPU threads of each point
    common = dict(
        memory=args.memory,
        walltime=args.walltime,
        queue=args.queue,
        account=args.account,
        job_script_prologue=[*args.prologue, f"export LBTRACK_CPU_THREADS={threads}"],
    )
    if gpu:  # one worker, one Dask thread: one point at a time on the job's GPU
        common |= dict(cores=1, processes=1)
        if args.system == "slurm":
            return SLURMCluster(**common, job_cpu=args.cores, job_extra_directives=[f"--gres=gpu:{args.gpus_per_job}"])
        return PBSCluster(
            **common, resource_spec=f"select=1:ncpus={args.cores}:ngpus={args.gpus_per_job}:mem={args.memory}"
        )
    common |= dict(cores=args.cores, processes=args.cores)  # one single-threaded worker per core
    return SLURMCluster(**common) if args.system == "slurm" else PBSCluster(**common)


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    cluster = make_cluster(args)
    if args.dry_run:
        print(cluster.job_script())
        cluster.close()
        return 0
    cluster.scale(jobs=args.jobs)
    pathlib.Path(args.address_file).write_text(cluster.scheduler_address + "\n")
    print(f"scheduler {cluster.scheduler_address} (in {args.address_file}); dashboard {cluster.dashboard_link}")
    print("Ctrl-C to stop the cluster")
    try:
        while True:
            time.sleep(60)
    except KeyboardInterrupt:
        cluster.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Parameter sweeps on Dask: ``python -m pipelines.sweep SWEEP.toml --out DIR`` (``docs/SWEEPS.md``).

config.py   SWEEP.toml -> points (each a run of pipelines.run with its parameters)
cluster.py  a LocalCluster sized to the machine, or an existing scheduler
point.py    one point as a Dask task: the pipeline in a child process, its record
child.py    the child: lock, pipeline, flow summary, result.json
results.py  sweep.csv, sweep.parquet
report.py   report.html: the table and the outputs against each varied parameter
cli.py      the command: submit, progress, retry once, restart
"""

"""sweep.csv and sweep.parquet: one row per point, the varied parameters first, then the outputs.

Columns: ``point`` (the folder name), the varied parameters, ``status``
(done or failed), ``error``, the outputs (:data:`OUTPUTS`, with units), the
timings (:data:`TIMINGS`), ``attempts``, ``host`` and ``arch``. A failed
point's outputs are empty (CSV) or null (Parquet).
"""

from __future__ import annotations

import csv

from ..atomic import replaced_atomically

# output column -> what it is (units); the order of sweep.csv
OUTPUTS = {
    "droplets": "distinct droplets in the ground truth",
    "mean_diameter_lu": "mean equivalent diameter (lu)",
    "diameter_cv": "coefficient of variation of the diameters",
    "mean_velocity_lu_per_ts": "mean streamwise droplet velocity (lu/ts)",
    "breakups": "break-up events",
    "merges": "merge events",
    "ap50": "detection AP@0.5",
    "MOTA": "MOTA",
    "IDF1": "IDF1",
    "HOTA": "HOTA",
    "centroid_rmse_px": "centroid RMSE of the tracks (px)",
}
#: the events found (pipelines.lineage_stage), scored against the solver's (pipelines.event_metrics)
EVENT_KINDS = ("breakup", "merge", "birth")
OUTPUTS |= {
    f"{kind}_{n}": f"{kind}s {what}"
    for kind in EVENT_KINDS
    for n, what in (
        ("true", "in the solver's events"),
        ("found", "found"),
        ("matched", "found and true"),
    )
}
TIMINGS = {
    "wall_s": "wall time of the point (s)",
    "cpu_s": "CPU time of the point (s)",
    "simulation_s": "wall time of the simulation (s)",
    "lbm_mlups": "solver speed (MLUPS)",
    "detect_s": "detection (s)",
    "track_s": "tracking (s)",
    "peak_rss_mb": "peak memory of the point (MB)",
    "bytes_kept": "bytes kept in the point's folder",
}


def table_rows(varied_keys: list[str], records: list[dict]) -> list[dict]:
    """One flat dict per record, every row with the same columns."""
    rows = []
    for r in records:
        row = {"point": r["name"]}
        row |= {k: r["varied"].get(k) for k in varied_keys}
        row |= {"status": r["status"], "error": r.get("error") or ""}
        row |= {k: r.get("outputs", {}).get(k) for k in OUTPUTS}
        row |= {k: r.get("timings", {}).get(k) for k in TIMINGS}
        row |= {"attempts": r.get("attempt"), "host": r.get("host"), "arch": r.get("arch")}
        rows.append(row)
    return rows


def write_tables(out_dir, varied_keys: list[str], records: list[dict]) -> list[dict]:
    """Write DIR/sweep.csv and DIR/sweep.parquet (each replaced atomically); the rows."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = table_rows(varied_keys, records)
    columns = list(rows[0]) if rows else ["point", *varied_keys, "status", "error", *OUTPUTS, *TIMINGS]
    with replaced_atomically(out_dir / "sweep.csv", out_dir / "sweep.parquet") as (csv_tmp, pq_tmp):
        with open(csv_tmp, "w", newline="") as f:
            w = csv.DictWriter(f, columns)
            w.writeheader()
            w.writerows({k: "" if v is None else v for k, v in row.items()} for row in rows)
        data = {}
        for c in columns:
            values = [row.get(c) for row in rows]
            if c in OUTPUTS or c in TIMINGS:  # numbers: one float type, null where a point failed
                values = [None if v is None else float(v) for v in values]
            data[c] = values
        pq.write_table(pa.table(data), pq_tmp)
    return rows

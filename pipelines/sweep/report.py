"""DIR/report.html of a sweep: the table of points and each output plotted against each varied parameter.

Self-contained (figures embedded as base64 PNG). In a plot against one
parameter, the points that share the values of all the other varied
parameters are joined by a line, so a grid reads as a family of curves.
"""

from __future__ import annotations

import base64
import html
import io

from matplotlib.figure import Figure  # no pyplot, no global backend: the user's session keeps its own

from ..report import STYLE, _fmt, _table
from .results import EVENT_KINDS, OUTPUTS, TIMINGS


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return f'<img src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'


def _tick(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def plot_against(rows: list[dict], key: str, varied_keys: list[str]) -> str:
    """One figure: every output of the done points against parameter ``key`` (an <img> tag)."""
    done = [r for r in rows if r["status"] == "done" and r.get(key) is not None]
    others = [k for k in varied_keys if k != key]
    xs = sorted({r[key] for r in done}, key=lambda v: (str(type(v)), v))
    numeric = _numeric(xs)
    position = (lambda v: v) if numeric else (lambda v: xs.index(v))
    families: dict = {}
    for r in done:
        families.setdefault(tuple(r.get(k) for k in others), []).append(r)
    names = [n for n in OUTPUTS if not n.startswith(EVENT_KINDS)]  # the event counts: pooled_events' table
    cols = 4
    fig = Figure(figsize=(14, 2.6 * ((len(names) + 3) // 4)))
    axes = fig.subplots((len(names) + cols - 1) // cols, cols)
    for ax, name in zip(axes.flat, names):
        for label, members in families.items():
            members = sorted(members, key=lambda r: position(r[key]))
            pts = [(position(r[key]), r[name]) for r in members if r[name] is not None]
            if pts:
                text = ", ".join(f"{k}={v}" for k, v in zip(others, label)) or None
                ax.plot(*zip(*pts), "o-", ms=4, label=text)
        ax.set_title(OUTPUTS[name], fontsize=9)
        ax.set_xlabel(key, fontsize=8)
        if len(xs) <= 8:  # the values the sweep ran, not a generic scale
            ax.set_xticks([position(v) for v in xs], [_tick(v) for v in xs])
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    if others and len(families) <= 8:
        axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    return _png(fig)


def pooled_events(rows: list[dict]) -> list[list]:
    """Per event kind: true, found, matched summed over the done points, and the pooled precision, recall, F1."""
    out = []
    for kind in EVENT_KINDS:
        n = {
            c: sum(r.get(f"{kind}_{c}") or 0 for r in rows if r["status"] == "done")
            for c in ("true", "found", "matched")
        }
        precision = n["matched"] / n["found"] if n["found"] else None
        recall = n["matched"] / n["true"] if n["true"] else None
        f1 = 2 * n["matched"] / (n["true"] + n["found"]) if n["true"] + n["found"] else None
        out.append([kind, n["true"], n["found"], n["matched"], precision, recall, f1])
    return out


def _point_link(row) -> str:
    name = html.escape(row["point"])
    return f'<a href="points/{name}/report.html">{name}</a>' if row["status"] == "done" else name


def write_report(path, title: str, rows: list[dict], varied_keys: list[str], notes: list[str]) -> None:
    """Write the sweep's report.html (``notes``: lines on how it ran: cluster, plan, timings)."""
    done = [r for r in rows if r["status"] == "done"]
    failed = [r for r in rows if r["status"] != "done"]
    s = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>lbtrack sweep: {html.escape(title)}</title>"
        f"<style>{STYLE}</style></head><body>",
        f"<h1>lbtrack sweep: {html.escape(title)}</h1>",
        f"<p>{len(rows)} points: {len(done)} done, {len(failed)} failed. Varied: "
        f"{', '.join(f'<code>{html.escape(k)}</code>' for k in varied_keys) or 'nothing'}. "
        "Each point is one run folder under <code>points/</code> with its own report.html.</p>",
        "<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>",
    ]
    if failed:
        s.append("<h2>Failed points</h2>")
        s.append(
            _table(
                ["point", "error", "attempts"],
                [[html.escape(r["point"]), _fmt(r["error"]), _fmt(r["attempts"])] for r in failed],
            )
        )
    for key in varied_keys:
        if len({str(r.get(key)) for r in done}) > 1:
            s.append(f"<h2>Outputs against {html.escape(key)}</h2>")
            s.append(plot_against(rows, key, varied_keys))
    s.append(
        "<h2>Events, pooled over the points</h2><p>Break-ups, merges and births found from the frames and "
        "the tracks (pipelines.lineage_stage), matched to the solver's settled events of the same kind within "
        "2 frames and one diameter, with the right droplets on each side (pipelines.event_metrics); counts "
        "summed over the done points.</p>"
    )
    s.append(
        _table(
            ["event", "true", "found", "matched", "precision", "recall", "F1"],
            [[html.escape(k), *(_fmt(v) for v in rest)] for k, *rest in pooled_events(rows)],
        )
    )
    s.append("<h2>All points</h2><p>Every column, with the errors, is in sweep.csv and sweep.parquet.</p>")
    columns = ["point", *varied_keys, "status", *OUTPUTS, "wall_s", "cpu_s"]
    body = [[_point_link(r)] + [_fmt(r.get(c)) for c in columns[1:]] for r in rows]
    s.append(f"<div style='overflow-x:auto'>{_table(columns, body)}</div>")
    s.append("<h2>Columns</h2><table>")
    s += [
        f"<tr><td>{html.escape(k)}</td><td style='text-align:left'>{html.escape(v)}</td></tr>"
        for k, v in {**OUTPUTS, **TIMINGS}.items()
    ]
    s.append("</table></body></html>")
    path.write_text("\n".join(s))

"""report.html: one self-contained page (figures embedded as base64 PNG) from metrics.json's content."""

from __future__ import annotations

import base64
import html
import json
import pathlib

# The paper's Table 1 (Durve et al.): detect+track frames per second
PAPER_FPS = {
    "simple_channel": {"1x Intel i3-2328M": 1.61, "16x Intel Xeon Platinum 8176": 8.14, "NVIDIA RTX 2060 Super": 400.0},
    "tapered_channel": {
        "1x Intel i3-2328M": 0.69,
        "16x Intel Xeon Platinum 8176": 5.10,
        "NVIDIA RTX 2060 Super": 370.0,
    },
}

LABELS = {"ap50": "detection AP@0.5", "centroid_rmse_px": "centroid RMSE (px)"}

STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:0.6em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}.pass{color:#0a6b0a;font-weight:bold}
.fail{color:#b00;font-weight:bold}img{max-width:100%;border:1px solid #ddd}code{background:#f4f4f4}
.note{background:#fff8e0;border-left:4px solid #e0b000;padding:0.4em 0.8em}"""


def _tracker_words(m) -> str:
    """How this run's tracker ran."""
    words = "with the droplet appearance embedder" if m["embedder"] else "motion only, no appearance embedder"
    if m.get("association", "deepsort") == "droplet":
        return words + ", droplet-aware association (measured boxes and centroids)"
    return words + ", as published"


def _img(path) -> str:
    data = base64.b64encode(pathlib.Path(path).read_bytes()).decode()
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(pathlib.Path(path).stem)}">'


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1000 else f"{v:.0f}"
    return html.escape(str(v))


def _table(header, rows) -> str:
    out = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>")
    return "\n".join(out) + "</table>"


def _verdict(ok) -> str:
    if ok is None:
        return "n/a"
    return '<span class="pass">pass</span>' if ok else '<span class="fail">MISSED</span>'


def _flicker_rows(f: dict | None) -> list:
    """The ground truth's labelling flicker undone (lbm.flicker), as rows of the "more" table."""
    if not f or "raw_breakups" not in f:
        return []
    return [
        (
            "ground truth: break-ups / merges in the frame-by-frame labels",
            f"{f['raw_breakups']} / {f['raw_merges']}",
        ),
        (
            "of which labelling flicker, undone: break-ups re-merged / merges split again within 2 frames",
            f"{f['breakups_remerged']} / {f['merges_resplit']}",
        ),
        ("ground truth scored: break-ups / merges", f"{f['breakups']} / {f['merges']}"),
    ]


def write_report(path, m: dict, figures: dict) -> pathlib.Path:
    """Write report.html from the metrics dict ``m`` and figure paths {name: png}."""
    name = m["scenario"]
    t, ph, det = m["tracking"], m["physics"], m["detection"]
    s = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>lbtrack: {html.escape(name)}</title>"
        f"<style>{STYLE}</style></head><body>",
        f"<h1>lbtrack validation report: {html.escape(name.replace('_', ' '))}</h1>",
        f"<p>{m['frames']} frames of {m['shape'][1]} x {m['shape'][0]} px, simulated by the colour-gradient "
        f"lattice Boltzmann solver (arch {html.escape(str(m['arch']['lbm']))}, "
        f"{html.escape(str(m['arch'].get('lbm_kernel', 'unknown')))} kernel); droplets detected by YOLOv3-tiny "
        f"trained on synthetic images only ({html.escape(m['arch']['detector'])}), linked by DeepSORT "
        f"({html.escape(_tracker_words(m))}); everything scored against the solver's exact phase-field droplets. "
        f"Machine: {html.escape(m['machine'])}. Generated {html.escape(m['created'])}.</p>",
    ]
    missed = [k for k, v in m["pass"].items() if v is False]
    if missed:
        oracle = m.get("ablations", {}).get("ground_truth_boxes")
        why = ""
        if oracle is not None:
            why = (
                f" Fed the ground-truth boxes instead of the detections, the same tracker scores MOTA "
                f"{oracle['MOTA']:.3f}, IDF1 {oracle['IDF1']:.3f}, HOTA {oracle['HOTA']:.3f}: "
                + (
                    "the detector is what limits this run (see the recall by droplet shape)."
                    if oracle["MOTA"] - t["MOTA"] > 0.05
                    else "the tracker is what limits this run."
                )
            )
        s.append(
            f"<p class='note'>Targets missed: {', '.join(html.escape(LABELS.get(k, k)) for k in missed)}. "
            f"The figures below are what was measured.{why}</p>"
        )
    s.append("<h2>Scenario</h2>")
    s.append(_table(["parameter", "value"], [(html.escape(k), _fmt(v)) for k, v in m["scenario_config"].items()]))
    s.append("<h2>Snapshot</h2>" + _img(figures["snapshot"]))
    s.append(
        "<h2>Trajectories</h2><p>Centroids of each track, measured in the image inside its box "
        "(top or left), and exact centroids of each droplet from the phase field (bottom or right), "
        "coloured by id.</p>" + _img(figures["trajectories"])
    )
    s.append(_img(figures["positions"]))
    if (pathlib.Path(path).parent / "video.mp4").exists():
        s.append(
            "<p>Video: <a href='video.mp4'>video.mp4</a> (boxes, ids, trailing trajectories).</p>"
            "<video src='video.mp4' controls muted style='max-width:100%'></video>"
        )
    s.append("<h2>Counts per frame</h2>" + _img(figures["counts"]))
    s.append("<h2>Metrics</h2>")
    rows = []
    for key, value, target, sense in m["target_table"]:
        ok = m["pass"].get(key)
        bound = "" if target is None else f"{'&le;' if sense == '<=' else '&ge;'} {target:g}"
        rows.append((html.escape(LABELS.get(key, key)), _fmt(value), bound, _verdict(ok)))
    s.append(_table(["metric", "measured", "target", ""], rows))
    s.append(
        _table(
            ["more", "value"],
            [
                ("DetA / AssA / LocA", f"{_fmt(t['DetA'])} / {_fmt(t['AssA'])} / {_fmt(t['LocA'])}"),
                ("MOTP (IoU)", _fmt(t["MOTP"])),
                ("ID switches", _fmt(t["IDSW"])),
                ("fragmentations", _fmt(t["Frag"])),
                ("mostly tracked / partly / mostly lost", f"{t['MT']} / {t['PT']} / {t['ML']}"),
                ("ground-truth droplets / track ids", f"{t['gt_ids']} / {t['tracker_ids']}"),
                ("TP / FN / FP (CLEAR)", f"{t['CLR_TP']} / {t['CLR_FN']} / {t['CLR_FP']}"),
                ("detection AP@0.5", _fmt(det["ap50"])),
                (
                    "centroid error median / max (px)",
                    f"{_fmt(ph['centroid_median_px'])} / {_fmt(ph['centroid_max_px'])}",
                ),
                (
                    "velocity error RMSE (px/frame; relative to mean speed)",
                    f"{_fmt(ph['velocity_rmse_px_per_frame'])} ({_fmt(ph['velocity_relative_rmse'])})",
                ),
                (
                    "break-ups: children with a new track / parent's track / unmatched",
                    f"{ph['breakup']['new_track']} / {ph['breakup']['parent_track']} / {ph['breakup']['unmatched']} "
                    f"of {ph['breakup']['children']} ({ph['breakup']['breakups']} break-ups)",
                ),
                *_flicker_rows(m.get("ground_truth_flicker")),
            ],
        )
    )
    events = ph.get("events")
    if events:
        s.append(
            "<h3>Births, break-ups and merges found from the frames</h3><p>Read from the droplets measured in "
            "consecutive frames (one region overlapping several in the next is a break-up, several one a merge, "
            "none a birth; labelling flicker undone as in the truth) and named by the tracks that follow them "
            "(<code>events.csv</code>, lineage in <code>res_track.txt</code>), matched to the solver's events of "
            "the same kind within 2 frames and one diameter, with the same droplets on each side.</p>"
        )
        s.append(
            _table(
                ["kind", "true", "found", "matched", "precision", "recall", "F1"],
                [
                    (k, v["true"], v["found"], v["matched"], _fmt(v["precision"]), _fmt(v["recall"]), _fmt(v["F1"]))
                    for k, v in events.items()
                ],
            )
        )
        if "events" in figures:
            s.append(_img(figures["events"]))
        if "event_snapshots" in figures:
            s.append("<p>A break-up and a merge found, the frame before and the frame of each.</p>")
            s.append(_img(figures["event_snapshots"]))
        if "events_along" in figures:
            s.append(
                "<p>Where along the channel: break-ups and merges per 100 frames in streamwise bins of "
                f"{ph['events_along']['bin_px']} px, the solver's and those found.</p>" + _img(figures["events_along"])
            )
    vel = ph.get("velocity")
    if vel and "velocity" in figures:
        s.append(
            "<h3>Velocity field of the dispersed phase</h3><p>Mean velocity per bin of "
            f"{vel['bin_px']} px from the tracks (central differences of the centroids, each droplet spread over "
            "the bins its ellipse covers) against the solver's velocity averaged over the nodes of uncut droplets "
            f"in the same bins and frames. Relative RMS difference {_fmt(vel['relative_rms'])} over the "
            f"{vel['bins_compared']} bins covered by at least {vel['min_samples']} droplet-frames (mean speed "
            f"there {_fmt(vel['mean_speed_lu_ts'])} lu/ts).</p>" + _img(figures["velocity"])
        )
    s.append("<h3>Centroid error</h3>" + _img(figures["centroid_errors"]))
    sizes = ph.get("sizes")
    if sizes and "sizes" in figures:
        s.append(
            "<h3>Droplet sizes</h3><p>Areas of the tracked droplets, measured in the frames by the solver's "
            "labelling rule (c &gt; 1/2 pixels a core owns, a pixel at the threshold's grey level counting half), "
            "against the solver's phi &gt; 0 node counts; "
            f"droplets cut by the frame's border left out on both sides. Medians {_fmt(sizes['tracked_median_px2'])} "
            f"and {_fmt(sizes['true_median_px2'])} px²; two-sample Kolmogorov-Smirnov distance "
            f"{_fmt(sizes['ks_distance'])} over {sizes['tracked']} and {sizes['true']} droplet-frames.</p>"
            + _img(figures["sizes"])
        )
    rec = det.get("recall_by_shape")
    if rec:
        s.append(
            "<h3>Detection recall by droplet shape</h3><p>Share of ground-truth droplet-frames found by a "
            "detection at IoU &ge; 0.5, by aspect ratio and by area.</p>"
        )
        s.append(
            _table(
                ["aspect ratio", "droplet-frames", "recall"],
                [(html.escape(b["bin"]), b["droplets"], _fmt(b["recall"])) for b in rec["aspect"]],
            )
        )
        s.append(
            _table(
                ["area", "droplet-frames", "recall"],
                [(html.escape(b["bin"]), b["droplets"], _fmt(b["recall"])) for b in rec["area"]],
            )
        )
    if m.get("ablations"):
        s.append("<h2>Ablations (same frames)</h2>")
        this = {
            "label": f"this run: DeepSORT {_tracker_words(m)}, detector trained on our recipe",
            **t,
            "ap50": det["ap50"],
            "centroid_rmse_px": ph["centroid_rmse_px"],
        }
        s.append(
            _table(
                ["variant", "AP@0.5", "MOTA", "IDF1", "HOTA", "ID switches", "centroid RMSE (px)"],
                [
                    (
                        html.escape(a["label"]),
                        _fmt(a.get("ap50")),
                        _fmt(a["MOTA"]),
                        _fmt(a["IDF1"]),
                        _fmt(a["HOTA"]),
                        _fmt(a["IDSW"]),
                        _fmt(a.get("centroid_rmse_px")),
                    )
                    for a in (this, *m["ablations"].values())
                ],
            )
        )
    if m.get("robustness"):
        s.append(
            "<h2>Robustness (the same frames as other cameras show them)</h2><p>Each variant goes through "
            "<code>pipelines.track</code>'s stages: the droplet size and the look (frames as they are, inverted, "
            "with stretched grey levels, or the camera-look detector) found from the first frames, detection at "
            "the detector's scale, tracking, scored against the ground truth mapped to the variant. "
            "Target: MOTA within 0.03 of the native frames'.</p>"
        )
        s.append(
            _table(
                ["variant", "frame (px)", "size (px)", "look", "scale", "MOTA", "drop", "IDF1", "HOTA", "within 0.03"],
                [
                    (
                        html.escape(r["variant"]),
                        f"{r['frame_size'][0]}x{r['frame_size'][1]}",
                        _fmt(r.get("droplet_size_px")),
                        html.escape(r.get("detector", "nothing detectable")),
                        _fmt(r.get("scale")),
                        _fmt(r["MOTA"]),
                        _fmt(r["mota_drop"]),
                        _fmt(r["IDF1"]),
                        _fmt(r["HOTA"]),
                        "yes" if r["within_tolerance"] else "no",
                    )
                    for r in m["robustness"]
                ],
            )
        )
    sp = m["speed"]
    s.append(
        "<h2>Speed</h2><p>Detection and tracking measured on this run's frames read from disk "
        "(detector forward passes and post-processing; tracker including the embedder when it "
        "is on, and the centroids).</p>"
    )
    rows = [
        (
            f"this run: {html.escape(m['machine'])}",
            _fmt(sp["detect_fps"]),
            _fmt(sp["track_fps"]),
            _fmt(sp["detect_track_fps"]),
            _fmt(sp.get("lbm_mlups")),
        )
    ]
    rows += [(f"paper: {html.escape(k)}", "", "", _fmt(v), "") for k, v in PAPER_FPS.get(name, {}).items()]
    s.append(_table(["machine", "detect fps", "track fps", "detect+track fps", "LBM MLUPS"], rows))
    s.append("<p>All numbers are in <code>metrics.json</code> beside this page.</p></body></html>")
    path = pathlib.Path(path)
    path.write_text("\n".join(s))
    return path


def write_metrics(path, m: dict) -> None:
    pathlib.Path(path).write_text(json.dumps(m, indent=1, default=float) + "\n")

"""Summary statistics of a frames file's ground truth (the acceptance figures of a run).

``python -m lbm inspect DIR/frames.h5`` prints them.
"""

from __future__ import annotations

import json

import numpy as np

from .framefile import read_frames_file, read_truth
from .identity import EVENT_DTYPE


def summarize(path, min_track_frames: int = 5, stuck_px: float = 2.0) -> dict:
    """Droplet counts, sizes, shapes and events of a frames file.

    * droplets: distinct ids; produced: ids born after frame 0;
    * size_cv: coefficient of variation of the per-droplet median equivalent
      diameter (droplets seen in >= ``min_track_frames`` frames, never cut);
    * mean_aspect / max_aspect: over rows not cut by the domain edge;
    * max_aspect_in_nozzle (tapered channel): largest aspect ratio downstream
      of the wide section;
    * stuck: droplets seen for >= 20 frames whose centroid moved less than
      ``stuck_px`` px over their life;
    * mean_velocity: mean streamwise (x) velocity of the droplets' centroids
      (lu/ts), over consecutive frames of one droplet cut by no domain edge.
    """
    with read_frames_file(path) as h5:
        truth = read_truth(h5)
        if "cut" not in (truth.dtype.names or ()) or "diameter" not in truth.dtype.names:
            raise ValueError(f"{path}: /truth lacks the solver's cut and diameter fields (not a solver frames file)")
        events = h5["events"][()] if "events" in h5 else np.zeros(0, EVENT_DTYPE)
        n_frames = int(h5["frames"].shape[0])
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in h5.attrs.items()}
    ok = ~truth["cut"]
    ids = np.unique(truth["droplet_id"])
    first = {i: truth["frame"][truth["droplet_id"] == i].min() for i in ids}
    diam, stuck = [], 0
    for i in ids:
        rows = truth[(truth["droplet_id"] == i)]
        good = rows[~rows["cut"]]
        if len(good) >= min_track_frames:
            diam.append(np.median(good["diameter"]))
        if len(rows) >= 20:
            moved = np.hypot(rows["cx"][-1] - rows["cx"][0], rows["cy"][-1] - rows["cy"][0])
            stuck += int(moved < stuck_px)
    diam = np.array(diam)
    kinds = events["kind"].astype(str) if len(events) else np.array([], str)
    per_frame = np.bincount(truth["frame"], minlength=n_frames) if len(truth) else np.zeros(n_frames, int)
    config = json.loads(attrs.get("scenario_config", "{}"))
    order = np.lexsort((truth["frame"], truth["droplet_id"]))
    t = truth[order]
    step = (t["droplet_id"][1:] == t["droplet_id"][:-1]) & (np.diff(t["frame"]) == 1) & ~t["cut"][1:] & ~t["cut"][:-1]
    dx = np.diff(t["cx"])[step] / config.get("steps_per_frame", 1)
    nozzle = {}
    if "wide_length" in config and ok.any():
        # the convergent nozzle and thin channel: downstream of the wide section
        down = ok & (truth["cx"] >= config["wide_length"])
        nozzle["max_aspect_in_nozzle"] = float(truth["aspect"][down].max()) if down.any() else float("nan")
    return {
        "scenario": attrs.get("scenario"),
        "frames": n_frames,
        "droplets": int(len(ids)),
        "produced": int(sum(1 for i in ids if first[i] > 0)),
        "per_frame_min": int(per_frame.min()) if n_frames else 0,
        "per_frame_max": int(per_frame.max()) if n_frames else 0,
        "mean_diameter": float(diam.mean()) if len(diam) else float("nan"),
        "size_cv": float(diam.std() / diam.mean()) if len(diam) > 1 else float("nan"),
        "mean_aspect": float(truth["aspect"][ok].mean()) if ok.any() else float("nan"),
        "max_aspect": float(truth["aspect"][ok].max()) if ok.any() else float("nan"),
        "breakups": int((kinds == "breakup").sum()),
        "merges": int((kinds == "merge").sum()),
        "exits": int((kinds == "exit").sum()),
        "stuck": stuck,
        "mean_velocity": float(dx.mean()) if len(dx) else float("nan"),
        **nozzle,
    }


def format_summary(s: dict) -> str:
    return json.dumps(s, indent=1)

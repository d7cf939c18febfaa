"""Training data made by the solver: random scenes, labelled with their exact droplets, mixed with synthetic tiles.

    python -m pipelines.scene_dataset --out data_scenes [--scenes 24] [--n-frames 16] [--synthetic 1200]

Each scene (``lbm.training_scenes.TrainingScene.draw(seed)``, seeds from
10000 up: random constrictions, expansions, steps and obstacles; emulsions of
packing 0.1-0.8; random droplet sizes, viscosity ratios, surface tensions and
repulsion strengths) is simulated into ``OUT/scenes/<seed>/frames.h5``, once:
a rerun reuses finished scenes and resumes interrupted ones. A scene that
goes unstable is recorded and left out. Every frame becomes a training
image labelled with the solver's exact boxes, in the solver's look or (a
share ``--camera-share``) in a random camera look
(``vision.detect.appearance``); ``--synthetic`` tiles of ``--recipe`` are
added. ``OUT/recipe.json`` records the scenes, what each cost, and the rule
(``OUT/gallery.png`` shows some of them with their labels):
no frame, geometry or seed of the validation channels.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np
from tqdm import tqdm

from lbm.backend import ARCHES
from lbm.errors import InstabilityError
from lbm.framefile import read_frames_file
from lbm.render import CONTINUOUS_LEVEL, DISPERSED_LEVEL
from lbm.training_scenes import FIRST_SEED, VALIDATION_SHAPES, TrainingScene
from lbtrack.cli_parser import CommandParser, Renamed, positive_int
from vision.detect.appearance import camera_image
from vision.detect.dataset import write_images
from vision.detect.synthetic import RECIPES, make_image

RULE = (
    "no frame, geometry or seed of the simple or tapered validation channel: the scenes are their own "
    f"scenario ('scene'), none of the channels' shapes {[f'{nx}x{ny}' for ny, nx in VALIDATION_SHAPES]}, "
    f"seeds from {FIRST_SEED}"
)


def simulate_once(scenario, out: pathlib.Path, arch="cpu"):
    """Simulate ``scenario`` into ``out/frames.h5`` unless that file holds all its frames already.

    An interrupted file resumes from its checkpoint. Returns lbm.simulate's summary, or None when
    the file was reused.
    """
    from lbm.simulate import has_checkpoint, simulate  # taichi only when something is simulated

    path = out / "frames.h5"
    resume = False
    if path.exists():
        with read_frames_file(path) as h5:
            done = h5["frames"].shape[0]
        resume = has_checkpoint(path)
        if done >= scenario.frames:
            return None
    return simulate(scenario, out, arch=arch, resume=resume, progress=False, overwrite=True)


def simulate_scene(seed: int, frames: int, out: pathlib.Path, arch="cpu") -> dict:
    """Simulate the scene of ``seed`` into ``out/frames.h5`` unless it is there; its record."""
    scene = TrainingScene.draw(seed, frames)
    path = out / "frames.h5"
    record = {"seed": seed, "kind": scene.kind, "shape": [scene.nx, scene.ny], "path": str(path)}
    try:
        summary = simulate_once(scene, out, arch)
    except InstabilityError as exc:
        return record | {"status": "unstable", "error": str(exc)}
    if summary is None:
        info = out / "scene.json"
        return json.loads(info.read_text()) if info.exists() else record | {"status": "done", "reused": True}
    with read_frames_file(path) as h5:
        kinds = h5["events"]["kind"][()] if len(h5["events"]) else np.zeros(0, "S8")
    record |= {
        "status": "done",
        "frames": summary["frames"],
        "droplets_labelled": summary["truth_rows"],
        "initial_droplets": len(scene.droplets),
        "breakups": int((kinds == b"breakup").sum()),
        "merges": int((kinds == b"merge").sum()),
        "wall_s": round(summary["wall_s"], 1),
        "mlups": round(summary["mlups"], 1),
        "parameters": {
            k: getattr(scene, k) for k in ("u_inlet", "tau_dispersed", "tau_continuous", "A", "beta", "A_h")
        },
    }
    (out / "scene.json").write_text(json.dumps(record, indent=1) + "\n")
    return record


def scene_images(path, camera_share: float, rng):
    """(image, boxes px) for every frame of a scene's frames file; ``camera_share`` of them in a camera look."""
    with read_frames_file(path) as h5:
        frames, solid, truth = h5["frames"][()], h5["solid"][()], h5["truth"][()]
    for k, frame in enumerate(frames):
        rows = truth[truth["frame"] == k]
        boxes = np.stack([rows["x"], rows["y"], rows["w"], rows["h"]], 1)
        if rng.random() < camera_share:
            conc = np.clip((frame.astype(float) - CONTINUOUS_LEVEL) / (DISPERSED_LEVEL - CONTINUOUS_LEVEL), 0, 1)
            frame = camera_image(np.where(solid, 0.0, conc), solid, rng)
        yield frame, boxes


def gallery(dataset, path, n=12, columns=4, tile=256) -> None:
    """``n`` training images evenly spaced through the dataset (scene frames first, then tiles), each cropped
    to ``tile`` px with its labels drawn, as one grid: ``path`` (png)."""
    from PIL import Image, ImageDraw

    from vision.detect.dataset import read_split

    images, boxes = read_split(dataset, "train")
    step = max(1, len(images) // n)
    grid = Image.new("RGB", (columns * tile, -(-n // columns) * tile))
    for k, idx in enumerate(range(0, step * n, step)[:n]):
        img, b = images[idx], boxes[idx]
        h, w = img.shape
        im = Image.fromarray(img).convert("RGB")
        draw = ImageDraw.Draw(im)
        for cx, cy, bw, bh in b * [w, h, w, h]:
            draw.rectangle([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], outline=(255, 60, 60))
        grid.paste(im.crop((0, 0, tile, tile)), ((k % columns) * tile, (k // columns) * tile))
    grid.save(path)


def build(out, scenes, frames, synthetic, recipe, camera_share, seed, arch="cpu") -> dict:
    """Simulate the scenes, write the mixed Darknet dataset into ``out``, and return its recipe record."""
    out = pathlib.Path(out)
    t0 = time.perf_counter()
    records = []
    bar = tqdm(range(FIRST_SEED + seed, FIRST_SEED + seed + scenes), desc="scenes", unit="scene")
    for s in bar:
        records.append(simulate_scene(s, frames, out / "scenes" / str(s), arch))
        bar.set_postfix(kind=records[-1]["kind"], status=records[-1]["status"])
    sim_s = time.perf_counter() - t0
    done = [r for r in records if r["status"] == "done"]
    rng = np.random.default_rng([seed, 1])

    def items():
        for r in done:
            yield from scene_images(r["path"], camera_share, rng)
        for k in range(synthetic):
            yield make_image(recipe, np.random.default_rng([seed, 2, k]))

    n_images = sum(r.get("frames", frames) for r in done) + synthetic
    write_images(out / "dataset", tqdm(items(), total=n_images, desc="images", mininterval=1.0))
    recipe_record = {
        "command": "python -m pipelines.scene_dataset " + " ".join(sys.argv[1:]),
        "rule": RULE,
        "scenes": len(records),
        "scenes_used": len(done),
        "scene_frames": sum(r.get("frames", 0) for r in done),
        "synthetic_tiles": synthetic,
        "synthetic_recipe": recipe,
        "camera_share_of_scene_frames": camera_share,
        "simulation_wall_s": round(sim_s, 1),
        "dataset": str((out / "dataset").resolve()),
        "records": records,
    }
    (out / "recipe.json").write_text(json.dumps(recipe_record, indent=1) + "\n")
    gallery(out / "dataset", out / "gallery.png", n=min(12, max(1, len(done)) * 3))
    return recipe_record


def main(argv=None) -> int:
    ap = CommandParser(prog="python -m pipelines.scene_dataset", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--out", required=True, help="folder: scenes/ (frames files), dataset/ (Darknet layout), recipe.json"
    )
    ap.add_argument("--scenes", type=positive_int, default=24, help="random scenes to simulate (default 24)")
    ap.add_argument("--n-frames", type=positive_int, default=16, help="frames per scene (default 16)")
    ap.add_argument(
        "--frames", dest="n_frames", type=positive_int, action=Renamed, new="--n-frames", help=argparse.SUPPRESS
    )
    ap.add_argument("--synthetic", type=int, default=1200, help="synthetic tiles mixed in (default 1200)")
    ap.add_argument("--recipe", default="camera", choices=RECIPES, help="their recipe (default camera)")
    ap.add_argument("--camera-share", type=float, default=0.5, help="share of scene frames in a camera look (0.5)")
    ap.add_argument("--seed", type=int, default=0, help="scene seeds start at 10000 + SEED; tiles drawn from it")
    ap.add_argument("--arch", default="cpu", choices=ARCHES, help="where the solver runs")
    a = ap.parse_args(argv)
    if a.n_frames < 2:
        ap.error("--n-frames must be >= 2")
    if a.synthetic < 0 or not 0 <= a.camera_share <= 1:
        ap.error("--synthetic must be >= 0 and --camera-share in [0, 1]")
    try:
        r = build(a.out, a.scenes, a.n_frames, a.synthetic, a.recipe, a.camera_share, a.seed, a.arch)
    except (ValueError, OSError, MemoryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"{r['scenes_used']} of {r['scenes']} scenes ({r['scene_frames']} frames, {r['simulation_wall_s']} s) "
        f"+ {r['synthetic_tiles']} {r['synthetic_recipe']} tiles -> {r['dataset']}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Random training scenes (lbm.training_scenes) and the dataset made from them (pipelines.scene_dataset)."""

import json
import math

import numpy as np
import pytest

from lbm.scenarios import SimpleChannel, TaperedChannel
from lbm.training_scenes import FIRST_SEED, KINDS, VALIDATION_SHAPES, TrainingScene

SEEDS = range(FIRST_SEED, FIRST_SEED + 40)


def test_a_scene_is_its_seed_and_seeds_differ():
    a, b = TrainingScene.draw(FIRST_SEED + 3), TrainingScene.draw(FIRST_SEED + 3)
    assert a.description() == b.description()
    assert TrainingScene.draw(FIRST_SEED + 4).description() != a.description()
    assert {TrainingScene.draw(s).kind for s in SEEDS} == set(KINDS)


def test_the_validation_channels_seeds_and_shapes_are_refused():
    with pytest.raises(ValueError, match="seeds start at"):
        TrainingScene.draw(1)
    for ny, nx in VALIDATION_SHAPES:
        with pytest.raises(ValueError, match="validation channel's shape"):
            TrainingScene(nx=nx, ny=ny).params()
    assert (SimpleChannel().ny, SimpleChannel().nx) in VALIDATION_SHAPES
    assert (TaperedChannel().ny, TaperedChannel().nx) in VALIDATION_SHAPES


@pytest.mark.parametrize("seed", SEEDS)
def test_every_scene_is_open_at_both_ends_and_its_emulsion_lies_in_the_fluid(seed):
    s = TrainingScene.draw(seed)
    s.params()
    solid = s.solid()
    assert (s.ny, s.nx) not in VALIDATION_SHAPES
    assert (~solid[:, 0]).sum() >= 20 and (~solid[:, -1]).sum() >= 20  # inlet and outlet
    assert len(s.droplets) >= 1
    phi = s.initial_phase()
    assert not (phi[solid] > -1).any()
    from scipy import ndimage

    clearance = ndimage.distance_transform_edt(~solid)
    for cx, cy, r in s.droplets:
        assert clearance[int(round(cy)), int(round(cx))] > r  # no droplet cut by a wall
    centres = np.array(s.droplets)[:, :2]
    radii = np.array(s.droplets)[:, 2]
    d = np.hypot(*(centres[:, None] - centres[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert (d - radii[:, None] - radii[None] > 0).all()  # films between all droplets
    # the fluid speed in the narrowest section stays at low Mach number
    heights = np.interp(np.arange(s.nx), *np.array(s.bottom).T) - np.interp(np.arange(s.nx), *np.array(s.top).T)
    assert s.u_inlet * heights[0] / heights.min() < 0.06
    # viscosities nu = (tau - 1/2)/3: continuous 0.05-0.25, dispersed 0.25-4x that, within 0.02-0.5
    assert 0.65 <= s.tau_continuous <= 1.25 and 0.56 - 1e-9 <= s.tau_dispersed <= 2.0 + 1e-9


def test_packings_span_sparse_to_dense():
    fractions = []
    for seed in SEEDS:
        s = TrainingScene.draw(seed)
        fill = ~s.solid()
        fill[:, int(max(x + r for x, _, r in s.droplets)) + 1 :] = False
        fractions.append(sum(math.pi * r * r for *_, r in s.droplets) / fill.sum())
    assert min(fractions) < 0.2 and max(fractions) > 0.55


def test_the_dataset_holds_every_frame_with_the_solvers_boxes_and_a_rerun_simulates_nothing(tmp_path):
    from pipelines.scene_dataset import main

    out = tmp_path / "scenes"
    args = ["--out", str(out), "--scenes", "1", "--n-frames", "2", "--synthetic", "3", "--camera-share", "0.5"]
    assert main(args) == 0
    recipe = json.loads((out / "recipe.json").read_text())
    assert recipe["scenes_used"] == 1 and recipe["scene_frames"] == 2 and "validation channel" in recipe["rule"]
    record = recipe["records"][0]
    assert record["seed"] == FIRST_SEED and record["status"] == "done" and record["wall_s"] > 0
    listing = (out / "dataset" / "train.txt").read_text().split()
    assert len(listing) == 5  # 2 scene frames + 3 tiles, none held out (every 20th is)
    import h5py

    from vision.conventions import from_yolo_labels

    with h5py.File(out / "scenes" / str(FIRST_SEED) / "frames.h5") as h5:
        truth, frames = h5["truth"][()], h5["frames"][()]
    for k in range(2):  # the labels are the solver's boxes, whatever the look
        rows = np.loadtxt(out / "dataset" / "labels" / f"{k:06d}.txt", ndmin=2)
        t = truth[truth["frame"] == k]
        got = from_yolo_labels(rows[:, 1:5], frames[k].shape)
        exact = np.stack([t["x"], t["y"], t["w"], t["h"]], 1)
        inside = (exact[:, 0] >= -0.5) & (exact[:, 0] + exact[:, 2] <= frames.shape[2] - 0.5)
        np.testing.assert_allclose(got, exact[inside], atol=1e-3)
    stamp = (out / "scenes" / str(FIRST_SEED) / "frames.h5").stat().st_mtime_ns
    assert main(args) == 0
    assert (out / "scenes" / str(FIRST_SEED) / "frames.h5").stat().st_mtime_ns == stamp

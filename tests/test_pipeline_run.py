"""A miniature pipeline end to end (quick simple channel, 24 frames) and its bad-input paths."""

import json
import pathlib

import h5py
import numpy as np
import pytest

from pipelines.run import main
from vision.track.mot_io import read_mot

QUICK = ["--quick", "--n-frames", "24", "--no-progress", "--arch", "cpu"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "simple"
    assert main("simple_channel", [*QUICK, "--out", str(out)]) == 0
    return out


def test_run_folder_has_every_file(run_dir):
    for name in (
        "frames.h5",
        "detections.csv",
        "tracks.txt",
        "gt.txt",
        "tracks.csv",
        "metrics.json",
        "report.html",
        "snapshot.png",
        "trajectories.png",
        "counts.png",
        "centroid_errors.png",
        "x_vs_time.png",
        "video.mp4",
    ):
        assert (run_dir / name).stat().st_size > 0, name
    assert not (run_dir / "video.partial.mp4").exists()


def test_metrics_are_in_range_and_the_report_embeds_its_figures(run_dir):
    m = json.loads((run_dir / "metrics.json").read_text())
    assert m["frames"] == 24
    for key in ("MOTA", "IDF1", "HOTA", "DetA", "AssA"):
        assert -1.0 <= m["tracking"][key] <= 1.0
    assert 0.5 <= m["detection"]["ap50"] <= 1.0  # the quick channel's droplets are easy
    assert m["physics"]["centroid_rmse_px"] < 5.0
    assert m["speed"]["detect_track_fps"] > 0
    assert set(m["pass"]) == set(m["targets"])
    assert set(m["ablations"]) == {"motion_only", "deepsort", "ground_truth_boxes", "paper_detector"}
    oracle = m["ablations"]["ground_truth_boxes"]
    assert oracle["MOTA"] >= 0.5  # the tracker on exact boxes
    assert sum(b["droplets"] for b in m["detection"]["recall_by_shape"]["aspect"]) == m["tracking"]["gt_dets"]
    f = m["ground_truth_flicker"]  # the labels' flicker undone (lbm.flicker)
    assert f["raw_breakups"] - f["breakups"] == f["breakups_remerged"] + f["merges_resplit"]
    rob = m["robustness"]  # the frames as other cameras show them, through pipelines.track's stages
    assert [r["variant"] for r in rob] == ["native", "inverted", "low contrast + noise", "0.5x", "2x"]
    assert rob[0]["MOTA"] is not None and rob[0]["mota_drop"] == 0 and rob[0]["droplet_size_px"] > 10
    assert rob[4]["frame_size"] == [2 * n for n in rob[0]["frame_size"]]
    page = (run_dir / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 5 and "MOTA" in page and "Robustness" in page


def test_mot_files_parse_and_match_the_truth(run_dir):
    gt, tracks = read_mot(run_dir / "gt.txt"), read_mot(run_dir / "tracks.txt")
    with h5py.File(run_dir / "frames.h5") as h5:
        truth = h5["truth"][()]
    assert len(gt) == len(truth) and gt[:, 0].min() >= 1 and gt[:, 0].max() <= 24
    assert len(tracks) and tracks[:, 0].min() >= 1 and np.all(tracks[:, 7:] == -1)
    header = (run_dir / "tracks.csv").read_text().splitlines()[0]
    assert header == "frame,track_id,x,y,w,h,cx,cy"


def test_video_decodes(run_dir):
    import cv2

    cap = cv2.VideoCapture(str(run_dir / "video.mp4"))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 24


def test_other_parameters_or_scenario_refuse_and_keep_the_frames(run_dir, capsys):
    before = (run_dir / "frames.h5").read_bytes()
    assert main("simple_channel", ["--quick", "--n-frames", "30", "--no-progress", "--out", str(run_dir)]) == 2
    assert main("tapered_channel", [*QUICK, "--out", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "other parameters" in err[0] and "'simple'" in err[1]
    assert (run_dir / "frames.h5").read_bytes() == before


def test_bad_frames_file_and_bad_weights_give_one_line(tmp_path, run_dir, capsys):
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    assert main("simple_channel", ["--frames", str(junk), "--out", str(tmp_path / "a"), "--no-progress"]) == 2
    with h5py.File(tmp_path / "empty.h5", "w") as h5:
        h5["other"] = np.zeros(3)
    assert (
        main("simple_channel", ["--frames", str(tmp_path / "empty.h5"), "--out", str(tmp_path / "b"), "--no-progress"])
        == 2
    )
    import torch

    torch.save({"not.a.layer": torch.zeros(3)}, tmp_path / "bad.pt")
    assert (
        main(
            "simple_channel",
            [
                "--frames",
                str(run_dir / "frames.h5"),
                "--weights",
                str(tmp_path / "bad.pt"),
                "--out",
                str(tmp_path / "c"),
                "--no-progress",
            ],
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3
    assert "not an HDF5 file" in err[0] and "without /frames" in err[1] and "do not match" in err[2]


def test_ctrl_c_during_detection_keeps_the_frames(run_dir, tmp_path, monkeypatch, capsys):
    import pipelines.run as run

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "copy"
    out.mkdir()
    (out / "frames.h5").write_bytes((run_dir / "frames.h5").read_bytes())
    (out / "simulation.json").write_bytes((run_dir / "simulation.json").read_bytes())
    monkeypatch.setattr(run, "detect_all", interrupted)
    assert run.main("simple_channel", [*QUICK, "--out", str(out)]) == 130
    assert "interrupted during the detection" in capsys.readouterr().err
    assert (out / "frames.h5").read_bytes() == (run_dir / "frames.h5").read_bytes()
    assert not (out / "detections.csv").exists()


def test_embedder_defaults_per_scenario_and_the_flag_overrides():
    from pipelines.run import SPECS, parser

    assert parser(SPECS["simple_channel"]).parse_args([]).embedder == "on"
    assert parser(SPECS["tapered_channel"]).parse_args([]).embedder == "off"
    assert parser(SPECS["tapered_channel"]).parse_args(["--embedder", "on"]).embedder == "on"


def test_an_output_that_cannot_be_a_folder_gives_one_line(tmp_path, run_dir, capsys):
    taken = tmp_path / "a-file"
    taken.write_text("keep me")
    args = ["--frames", str(run_dir / "frames.h5"), "--no-progress", "--no-video", "--no-ablations"]
    assert main("simple_channel", [*args, "--out", str(taken)]) == 2
    assert main("simple_channel", [*args, "--out", str(taken / "below")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error:") and "a-file" in line for line in err)
    assert taken.read_text() == "keep me"


def test_a_failed_report_write_leaves_the_previous_results_whole(run_dir, monkeypatch, capsys):
    import errno

    import pipelines.run as run

    before = {name: (run_dir / name).read_bytes() for name in ("report.html", "metrics.json", "tracks.txt")}

    def disk_full(path, *args):
        pathlib.Path(path).write_text("<html>half a rep")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(run, "write_report", disk_full)
    assert run.main("simple_channel", [*QUICK, "--out", str(run_dir), "--no-video", "--no-ablations"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error:") and "No space left on device" in err[-1]
    for name, content in before.items():  # the tracks are rewritten whole, with the same content
        assert (run_dir / name).read_bytes() == content, name
    assert not list(run_dir.glob(".*.partial"))


def test_metrics_follow_the_schema_and_an_old_file_is_named(run_dir, tmp_path):
    import json

    from pipelines.metrics_schema import SCHEMA_VERSION, read_metrics

    m = read_metrics(run_dir / "metrics.json")
    assert m["schema_version"] == SCHEMA_VERSION and "events" in m["physics"]
    sizes = m["physics"]["sizes"]  # the quick channel's droplets, measured as the solver counts them
    assert 0 <= sizes["ks_distance"] <= 0.3 and sizes["tracked_median_px2"] == pytest.approx(
        sizes["true_median_px2"], 0.05
    )
    assert (run_dir / "sizes.png").exists() and "Droplet sizes" in (run_dir / "report.html").read_text()
    assert (run_dir / "events.png").exists() and (run_dir / "events_along.png").exists()
    vel = m["physics"]["velocity"]
    assert vel["bin_px"] == 50 and vel["bins"] >= 1 and vel["min_samples"] == 20
    assert (run_dir / "velocity_field.png").exists() and "Velocity field" in (run_dir / "report.html").read_text()
    # 24 frames fill no bin with 20 droplet-frames; with 5 the two fields are compared, and agree
    import pandas as pd

    from pipelines.velocity_field import velocity_metrics

    rows = pd.read_csv(run_dir / "tracks.csv")[["frame", "track_id", "x", "y", "w", "h", "cx", "cy"]].to_numpy()
    rows = np.insert(rows, 6, 1.0, axis=1)  # the conf column of the pipelines' rows
    with h5py.File(run_dir / "frames.h5") as h5:
        sums, spf = h5["velocity"][()], int(h5.attrs["steps_per_frame"])
        bin_px = int(h5["velocity"].attrs["bin_px"])
        few = velocity_metrics(rows, sums, h5["frames"].shape[1:], spf, bin_px, min_samples=5)
    assert few["bins_compared"] >= 1 and few["relative_rms"] < 0.15, few
    along = m["physics"]["events_along"]
    assert len(along["breakup"]["solver"]) == -(-m["shape"][1] // along["bin_px"])
    old = {k: v for k, v in m.items() if k != "schema_version"}
    (tmp_path / "metrics.json").write_text(json.dumps(old))
    with pytest.raises(ValueError, match="schema version 1; this lbtrack reads version"):
        read_metrics(tmp_path / "metrics.json")
    renamed = dict(m, speed={k: v for k, v in m["speed"].items() if k != "detect_s"})
    (tmp_path / "metrics.json").write_text(json.dumps(renamed))
    with pytest.raises(ValueError, match="has no 'speed.detect_s'"):
        read_metrics(tmp_path / "metrics.json")

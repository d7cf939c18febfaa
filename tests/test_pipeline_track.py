"""python -m pipelines.track on a folder of images and on a video, and its bad-input errors."""

import numpy as np
import pytest
from PIL import Image

from pipelines.track import main
from vision.detect.synthetic import Droplet, render
from vision.track.mot_io import read_mot


def _frames(n=8):
    """A droplet train moving 6 px per frame to the right."""
    out = []
    for k in range(n):
        drops = [Droplet(40 + 6 * k + 70 * j, 64, 16, 15, 0.0, np.zeros(4), np.zeros(4)) for j in range(3)]
        img, _ = render(drops, (128, 288), np.random.default_rng(k), noise=1.0)
        out.append(img)
    return out


def test_folder_of_images_and_a_video(tmp_path, capsys):
    import imageio_ffmpeg

    folder = tmp_path / "images"
    folder.mkdir()
    video = imageio_ffmpeg.write_frames(
        str(tmp_path / "clip.mp4"), (288, 128), pix_fmt_in="gray", codec="libx264", quality=9, macro_block_size=16
    )
    video.send(None)
    for k, img in enumerate(_frames()):
        Image.fromarray(img).save(folder / f"frame{k:03d}.png")
        video.send(np.ascontiguousarray(img))
    video.close()
    assert main([str(folder), "--out", str(tmp_path / "a"), "--no-progress"]) == 0
    tracks = read_mot(tmp_path / "a" / "tracks.txt")
    assert len(np.unique(tracks[:, 1])) == 3  # three droplets, three tracks
    assert (tmp_path / "a" / "video.mp4").stat().st_size > 0
    page = (tmp_path / "a" / "report.html").read_text()  # the report without truth: figures embedded
    assert page.count("data:image/png;base64,") == 6 and "trajectories.csv" in page and "Sizes" in page
    assert "Velocity field" in page and (tmp_path / "a" / "velocity_field.png").stat().st_size > 0
    table = (tmp_path / "a" / "trajectories.csv").read_text().splitlines()
    assert table[0].startswith("frame,particle,x,y,size,mass,") and len(table) == 1 + len(tracks)
    assert main([str(tmp_path / "clip.mp4"), "--out", str(tmp_path / "b"), "--no-progress", "--no-video"]) == 0
    assert "8 frames (video, 288x128)" in capsys.readouterr().out
    assert len(np.unique(read_mot(tmp_path / "b" / "tracks.txt")[:, 1])) == 3


def test_undecodable_video_and_missing_input(tmp_path, capsys):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"\x00" * 100)
    assert main([str(bad), "--out", str(tmp_path / "o")]) == 2
    assert main([str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {bad}: video cannot be decoded", f"error: {tmp_path / 'nothing'}: no such file or folder"]
    assert not (tmp_path / "o").exists()


def test_a_video_that_ends_early_is_tracked_with_a_warning(tmp_path, capsys):
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(
        str(tmp_path / "clip.mp4"),
        (288, 128),
        pix_fmt_in="gray",
        codec="libx264",
        quality=9,
        macro_block_size=16,
        output_params=["-movflags", "+faststart"],  # the index first: a cut file still declares 40 frames
    )
    writer.send(None)
    for img in _frames(40):
        writer.send(np.ascontiguousarray(img))
    writer.close()
    data = (tmp_path / "clip.mp4").read_bytes()
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) // 2])  # a download that stopped half-way
    assert main([str(tmp_path / "cut.mp4"), "--out", str(tmp_path / "o"), "--no-progress", "--no-video"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(err) == 1 and "declares 40 frames" in err[0] and "could be decoded" in err[0]


def _folder(path, frames):
    path.mkdir()
    for k, img in enumerate(frames):
        Image.fromarray(img).save(path / f"frame{k:03d}.png")
    return path


def test_droplets_at_another_magnification_are_found_at_the_detectors_scale(tmp_path, capsys):
    import json

    from vision.detect.scale import resample

    big = _folder(tmp_path / "big", [resample(f, 3.0) for f in _frames()])  # droplets ~95 px across
    for name, extra in (("est", []), ("given", ["--droplet-size", "95"])):
        assert main([str(big), "--out", str(tmp_path / name), "--no-progress", "--no-video", *extra]) == 0
        summary = json.loads((tmp_path / name / "track.json").read_text())
        assert summary["scale"] == pytest.approx(35 / 95, rel=0.15) and not summary["dark_droplets"]
        tracks = read_mot(tmp_path / name / "tracks.txt")
        assert len(np.unique(tracks[:, 1])) == 3
        np.testing.assert_allclose(np.median(tracks[:, 4]), 3 * 33, rtol=0.1)  # boxes in the input's pixels
    assert "estimated from 4 frames" in capsys.readouterr().out


def test_frames_with_nothing_to_detect_stop_with_exit_3(tmp_path, capsys):
    rng = np.random.default_rng(0)
    blank = _folder(tmp_path / "blank", [np.full((128, 288), 25, np.uint8)] * 6)
    noise = _folder(tmp_path / "noise", [np.clip(rng.normal(128, 10, (128, 288)), 0, 255).astype(np.uint8)] * 6)
    assert main([str(blank), "--out", str(tmp_path / "a"), "--no-progress"]) == 3
    assert main([str(noise), "--out", str(tmp_path / "b"), "--no-progress", "--droplet-size", "30"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("error: ") and "no droplets the detector can find" in e for e in err)
    assert "--droplet-size PX sets the scale" in err[0] and "with 30 px droplets" in err[1]
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()  # nothing half-written
    one = sorted(blank.iterdir())[0]  # one image of them: the message names the file
    assert main([str(one), "--out", str(tmp_path / "c"), "--no-progress"]) == 3
    assert capsys.readouterr().err.startswith(f"error: {one}: no droplets the detector can find in the image")


def test_dark_droplets_on_a_bright_background_are_tracked_on_inverted_frames(tmp_path):
    import json

    inverted = _folder(tmp_path / "inv", [255 - f for f in _frames()])
    assert main([str(inverted), "--out", str(tmp_path / "o"), "--no-progress", "--no-video"]) == 0
    summary = json.loads((tmp_path / "o" / "track.json").read_text())
    assert summary["detector"] == "native, inverted" and summary["dark_droplets"] and summary["scale"] == 1.0
    tracks = read_mot(tmp_path / "o" / "tracks.txt")
    assert len(np.unique(tracks[:, 1])) == 3
    # the same frames upright: the native detector as it is, bright droplets
    upright = _folder(tmp_path / "up", _frames())
    assert main([str(upright), "--out", str(tmp_path / "u"), "--no-progress", "--no-video"]) == 0
    summary = json.loads((tmp_path / "u" / "track.json").read_text())
    assert summary["detector"] == "native" and not summary["dark_droplets"] and summary["association"] == "droplet"
    # boxes measured in the image by the solver's rule: the same droplets' boxes from either polarity
    up = read_mot(tmp_path / "u" / "tracks.txt")

    def boxes(t):
        return t[np.lexsort((t[:, 2], t[:, 0]))][:, [0, 2, 3, 4, 5]]

    np.testing.assert_array_equal(boxes(tracks), boxes(up))


def test_camera_frames_box_the_droplets_not_the_gaps_between_them():
    """Large rimmed droplets in a channel: the plugs between them look like droplets to the network, less surely
    (0.28-0.30 here); on camera frames its threshold is CAMERA_CONF, on the solver's SOLVER_CONF."""
    from pipelines.sources import ArraySource
    from pipelines.track import CAMERA_CONF, SOLVER_CONF, confidence_threshold, detect_source
    from vision.conventions import matched_pairs
    from vision.detect import optics

    grey, truth = optics.channel_droplets(np.random.default_rng([77, 0]), (300, 900), diameter=70, n=6, rim=5)
    dets, settings, _ = detect_source(ArraySource(grey[None]), progress=False)
    assert settings["conf"] == CAMERA_CONF
    assert matched_pairs(truth, dets[0]) == len(truth) == len(dets[0]) == 6
    at_solver_threshold, _, _ = detect_source(ArraySource(grey[None]), conf=SOLVER_CONF, progress=False)
    assert len(at_solver_threshold[0]) > 6  # what the threshold is for: the gaps' boxes
    assert confidence_threshold(type("F", (), {"kind": "frames file"})()) == SOLVER_CONF

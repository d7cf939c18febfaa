"""Bad input to every command: one ``error:`` line, exit code 2, and no file that existed is changed.

Each case runs the real command in a child process, two at a time. The
table is ``CASES``; ``RELIABILITY.md`` lists it with what each case tests.
"""

import concurrent.futures
import hashlib
import pathlib
import struct
import subprocess
import sys
import zlib

import h5py
import numpy as np
import pytest

from lbm.droplets import TRUTH_DTYPE
from lbm.framefile import FramesWriter

# (id, module, arguments); in arguments, {d} is the folder of the fixture files
CASES = [
    # the solver's command line
    ("simulate-frames-1", "lbm", "simulate simple --quick --n-frames 1 --out {d}/new"),
    ("simulate-spf-0", "lbm", "simulate simple --quick --steps-per-frame 0 --out {d}/new"),
    ("simulate-spf-negative", "lbm", "simulate simple --quick --steps-per-frame -10 --out {d}/new"),
    ("simulate-u-too-fast", "lbm", "simulate simple --quick --u-inlet 0.5 --out {d}/new"),
    ("simulate-u-nan", "lbm", "simulate simple --quick --u-inlet nan --out {d}/new"),
    ("simulate-A-inf", "lbm", "simulate simple --quick --A inf --out {d}/new"),
    ("simulate-A-negative", "lbm", "simulate simple --quick --A -1 --out {d}/new"),
    ("simulate-Ah-text", "lbm", "simulate simple --quick --A-h strong --out {d}/new"),
    ("simulate-bad-arch", "lbm", "simulate simple --quick --arch tpu --out {d}/new"),
    ("simulate-bad-scenario", "lbm", "simulate spiral --out {d}/new"),
    ("simulate-resume-nothing", "lbm", "simulate simple --quick --resume --out {d}/new"),
    ("simulate-existing-file", "lbm", "simulate simple --quick --out {d}/run"),
    ("simulate-out-is-a-file", "lbm", "simulate simple --quick --out {d}/junk.h5"),
    ("simulate-resume-junk", "lbm", "simulate simple --quick --resume --out {d}/junkrun"),
    ("demo-steps-0", "lbm", "demo --steps 0 --out {d}/new"),
    ("inspect-missing", "lbm", "inspect {d}/missing.h5"),
    ("inspect-not-hdf5", "lbm", "inspect {d}/junk.h5"),
    ("inspect-no-frames", "lbm", "inspect {d}/empty.h5"),
    ("inspect-no-truth", "lbm", "inspect {d}/notruth.h5"),
    ("inspect-truncated", "lbm", "inspect {d}/truncated.h5"),
    # the pipelines
    ("pipeline-frames-missing", "pipelines.simple_channel", "--frames {d}/missing.h5 --out {d}/new"),
    ("pipeline-frames-junk", "pipelines.simple_channel", "--frames {d}/junk.h5 --out {d}/new"),
    ("pipeline-frames-no-truth", "pipelines.simple_channel", "--frames {d}/notruth.h5 --out {d}/new"),
    ("pipeline-truth-bad-fields", "pipelines.simple_channel", "--frames {d}/badtruth.h5 --out {d}/new"),
    ("pipeline-truth-absurd-frame", "pipelines.tapered_channel", "--frames {d}/farframe.h5 --out {d}/new"),
    ("pipeline-huge-declared-frames", "pipelines.simple_channel", "--frames {d}/huge.h5 --out {d}/new"),
    ("pipeline-conf-0", "pipelines.simple_channel", "--frames {d}/good.h5 --conf 0 --out {d}/new"),
    ("pipeline-conf-above-1", "pipelines.simple_channel", "--frames {d}/good.h5 --conf 1.5 --out {d}/new"),
    ("pipeline-conf-nan", "pipelines.simple_channel", "--frames {d}/good.h5 --conf nan --out {d}/new"),
    ("pipeline-n-frames-0", "pipelines.simple_channel", "--quick --n-frames 0 --out {d}/new"),
    ("pipeline-n-frames-1", "pipelines.simple_channel", "--quick --n-frames 1 --out {d}/new"),
    ("pipeline-weights-missing", "pipelines.simple_channel", "--frames {d}/good.h5 --weights {d}/no.pt --out {d}/new"),
    ("pipeline-weights-junk", "pipelines.simple_channel", "--frames {d}/good.h5 --weights {d}/junk.pt --out {d}/new"),
    ("pipeline-cfg-junk", "pipelines.simple_channel", "--frames {d}/good.h5 --cfg {d}/junk.cfg --out {d}/new"),
    ("pipeline-out-is-a-file", "pipelines.tapered_channel", "--frames {d}/good.h5 --out {d}/junk.h5"),
    ("pipeline-other-scenario", "pipelines.tapered_channel", "--quick --out {d}/run"),
    ("pipeline-bad-backend", "pipelines.simple_channel", "--backend tensorrt --out {d}/new"),
    ("track-missing", "pipelines.track", "{d}/missing.mp4 --out {d}/new"),
    ("track-empty-folder", "pipelines.track", "{d}/emptydir --out {d}/new"),
    ("track-folder-of-text", "pipelines.track", "{d}/textdir --out {d}/new"),
    ("track-fps-0", "pipelines.track", "{d}/good.h5 --fps 0 --out {d}/new"),
    ("track-conf-negative", "pipelines.track", "{d}/good.h5 --conf -1 --out {d}/new"),
    ("track-out-is-a-file", "pipelines.track", "{d}/good.h5 --out {d}/junk.h5"),
    ("track-huge-declared-frames", "pipelines.track", "{d}/huge.h5 --out {d}/new"),
    ("track-huge-image", "pipelines.track", "{d}/bombdir --out {d}/new"),
    # the detector's commands
    ("evaluate-frames-missing", "vision.evaluate", "--frames {d}/missing.h5"),
    ("evaluate-frames-no-truth", "vision.evaluate", "--frames {d}/notruth.h5"),
    ("evaluate-data-not-a-dataset", "vision.evaluate", "--data {d}/emptydir"),
    ("evaluate-weights-junk", "vision.evaluate", "--weights {d}/junk.pt --n 2"),
    ("evaluate-n-0", "vision.evaluate", "--n 0"),
    ("evaluate-huge-declared-frames", "vision.evaluate", "--frames {d}/huge.h5"),
    ("train-data-missing", "vision.train", "--data {d}/nodata --out {d}/new"),
    ("train-batch-0", "vision.train", "--data {d}/emptydir --batch 0 --out {d}/new"),
    ("train-input-not-32", "vision.train", "--data {d}/emptydir --input 100 --out {d}/new"),
    ("train-lr-negative", "vision.train", "--data {d}/emptydir --lr -1 --out {d}/new"),
    ("export-weights-missing", "vision.export", "--format onnx --weights {d}/no.pt --out {d}/new"),
    ("export-bad-format", "vision.export", "--format tflite --out {d}/new"),
    ("dataset-n-0", "vision.dataset", "--out {d}/new --n 0"),
    ("dataset-bad-recipe", "vision.dataset", "--out {d}/new --n 2 --recipe galaxy"),
    ("train-embedder-steps-0", "vision.train_embedder", "--steps 0 --out {d}/new/e.pt"),
    ("export-weights-a-list", "vision.export", "--format onnx --weights {d}/list.pt --out {d}/new"),
    ("export-weights-model-an-int", "vision.export", "--format darknet --weights {d}/modelint.pt --out {d}/new"),
    ("export-weights-not-tensors", "vision.export", "--format onnx --weights {d}/strings.pt --out {d}/new"),
    ("export-out-is-a-file", "vision.export", "--format onnx --out {d}/junk.h5"),
    ("dataset-out-is-a-file", "vision.dataset", "--out {d}/junk.h5 --n 2"),
    ("evaluate-float-frames-out-of-range", "vision.evaluate", "--frames {d}/floatframes.h5"),
    ("evaluate-weights-a-list", "vision.evaluate", "--weights {d}/list.pt --n 2"),
    ("train-embedder-out-under-a-file", "vision.train_embedder", "--steps 1 --out {d}/junk.h5/e.pt"),
    ("track-weights-a-list", "pipelines.track", "{d}/good.h5 --weights {d}/list.pt --out {d}/new"),
    ("track-tiff-junk", "pipelines.track", "{d}/junk.tif --out {d}/new"),
    ("track-um-per-px-negative", "pipelines.track", "{d}/good.h5 --um-per-px -1 --out {d}/new"),
    ("track-fps-nan", "pipelines.track", "{d}/good.h5 --fps nan --out {d}/new"),
    ("track-video-fps-0", "pipelines.track", "{d}/good.h5 --video-fps 0 --out {d}/new"),
    ("track-float-frames-out-of-range", "pipelines.track", "{d}/floatframes.h5 --out {d}/new"),
    ("finetune-folder-missing", "vision.finetune", "{d}/nodata --out {d}/new"),
    ("finetune-no-labels", "vision.finetune", "{d}/textdir --out {d}/new"),
    ("finetune-cvat-not-xml", "vision.finetune", "{d}/cvatjunk --out {d}/new"),
    ("finetune-cvat-box-not-numbers", "vision.finetune", "{d}/cvatbad --out {d}/new"),
    ("finetune-labelme-image-missing", "vision.finetune", "{d}/labelmedir --out {d}/new"),
    ("finetune-yolo-rows-junk", "vision.finetune", "{d}/yolojunk --out {d}/new"),
    ("finetune-nothing-labelled", "vision.finetune", "{d}/yoloempty --out {d}/new"),
    ("finetune-share-1", "vision.finetune", "{d}/yoloempty --synthetic-share 1 --out {d}/new"),
    ("finetune-out-is-a-file", "vision.finetune", "{d}/yoloempty --out {d}/junk.h5"),
    # the umbrella command
    ("lbtrack-unknown-command", "lbtrack", "fly"),
    ("lbtrack-run-unknown-pipeline", "lbtrack", "run sideways"),
    ("lbtrack-track-missing", "lbtrack", "track {d}/missing.mp4 --out {d}/new"),
    ("lbtrack-export-weights-model-an-int", "lbtrack", "export --format onnx --weights {d}/modelint.pt --out {d}/new"),
    ("lbtrack-dataset-out-is-a-file", "lbtrack", "dataset --out {d}/junk.h5 --n 2"),
    ("lbtrack-evaluate-float-frames", "lbtrack", "evaluate --frames {d}/floatframes.h5"),
    ("lbtrack-finetune-no-labels", "lbtrack", "finetune {d}/emptydir --out {d}/new"),
]
# lines other programs print that are not ours: Taichi's banner and warnings
FOREIGN = ("[Taichi]", "[W ", "[I ")


def _png_header(width, height) -> bytes:
    """The bytes of a PNG that declares width x height px and holds no image data."""

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b"")


def _tiny_frames(path, n=3, truth_rows=None, truth_dtype=TRUTH_DTYPE, attrs=None):
    """A small valid frames file: n frames 32 x 48 with one droplet row per frame."""
    solid = np.zeros((32, 48), bool)
    w = FramesWriter(path, (32, 48), solid, attrs or {"scenario": "simple", "steps_per_frame": 10})
    for k in range(n):
        frame = np.full((32, 48), 20, np.uint8)
        frame[10:20, 10 + k : 20 + k] = 230
        truth = np.zeros(1, TRUTH_DTYPE)
        truth["frame"], truth["droplet_id"] = k, 1
        truth["x"], truth["y"], truth["w"], truth["h"] = 9.5 + k, 9.5, 10, 10
        w.append(frame, 10 * k, truth, np.zeros(0, w.h5["events"].dtype))
    w.close()
    if truth_rows is not None:  # replace /truth
        with h5py.File(path, "a") as h:
            del h["truth"]
            h["truth"] = np.asarray(truth_rows, truth_dtype)


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    return make_fixture_files(tmp_path_factory.mktemp("bad"))


def make_fixture_files(d: pathlib.Path) -> pathlib.Path:
    """The bad (and a few good) files the cases name, in folder ``d``."""
    (d / "junk.h5").write_text("not hdf5")
    (d / "junk.pt").write_bytes(b"not a torch file")
    (d / "junk.cfg").write_text("[net]\nwidth=32\n[convolutional]\nactivation=mish\n")
    with h5py.File(d / "empty.h5", "w") as h:
        h["other"] = np.zeros(3)
    with h5py.File(d / "notruth.h5", "w") as h:
        h["frames"] = np.zeros((2, 32, 48), np.uint8)
    _tiny_frames(d / "good.h5")
    data = (d / "good.h5").read_bytes()
    (d / "truncated.h5").write_bytes(data[: len(data) // 2])
    _tiny_frames(d / "badtruth.h5", truth_rows=[(0, 1)], truth_dtype=[("frame", "i4"), ("droplet_id", "i4")])
    far = np.zeros(1, TRUTH_DTYPE)
    far["frame"], far["droplet_id"], far["w"], far["h"] = 10**9, 1, 10, 10
    _tiny_frames(d / "farframe.h5", truth_rows=far)
    with h5py.File(d / "huge.h5", "w") as h:  # a few kB on disk, 10^14 bytes declared
        h.create_dataset("frames", (10**6, 10**4, 10**4), np.uint8, chunks=(1, 64, 64))
        h["truth"] = np.zeros(0, TRUTH_DTYPE)
    (d / "bombdir").mkdir()  # a PNG whose header declares 30000 x 30000 px (a few bytes on disk)
    (d / "bombdir" / "frame000.png").write_bytes(_png_header(30000, 30000))
    (d / "emptydir").mkdir()
    (d / "textdir").mkdir()
    (d / "textdir" / "notes.txt").write_text("no images here")
    (d / "run").mkdir()
    _tiny_frames(d / "run" / "frames.h5")
    import torch

    torch.save([1, 2, 3], d / "list.pt")  # valid torch files that are not state dicts
    torch.save({"model": 3}, d / "modelint.pt")
    torch.save({"conv.weight": "not a tensor"}, d / "strings.pt")
    with h5py.File(d / "floatframes.h5", "w") as h:  # float frames outside [0, 1]
        h["frames"] = np.full((2, 32, 48), 3.0)
        h["solid"] = np.zeros((32, 48), bool)
        h["truth"] = np.zeros(0, TRUTH_DTYPE)
    (d / "junk.tif").write_bytes(b"II*\x00 a TIFF header and nothing else")
    (d / "junkrun").mkdir()
    (d / "junkrun" / "frames.h5").write_text("not hdf5")
    _labelled_folders(d)
    return d


def _labelled_folders(d: pathlib.Path) -> None:
    """Folders of labelled frames (lbtrack finetune) with one thing wrong each."""
    from PIL import Image

    (d / "cvatjunk").mkdir()
    (d / "cvatjunk" / "annotations.xml").write_text("<annotations><image name='a.png'>")
    (d / "cvatbad").mkdir()
    Image.fromarray(np.zeros((32, 48), np.uint8)).save(d / "cvatbad" / "a.png")
    (d / "cvatbad" / "annotations.xml").write_text(
        "<annotations><image name='a.png'><box label='droplet' xtl='one' ytl='2' xbr='9' ybr='9'/></image>"
        "</annotations>"
    )
    (d / "labelmedir").mkdir()
    (d / "labelmedir" / "a.json").write_text('{"imagePath": "gone.png", "shapes": []}')
    for name, rows in (("yolojunk", "0 half a droplet\n"), ("yoloempty", "")):
        (d / name).mkdir()
        Image.fromarray(np.zeros((32, 48), np.uint8)).save(d / name / "a.png")
        (d / name / "a.txt").write_text(rows)


def _checksums(d: pathlib.Path) -> dict:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def results(fixtures):
    before = _checksums(fixtures)

    def run(case):
        _, module, args = case
        cmd = [sys.executable, "-m", module, *args.format(d=fixtures).split()]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=fixtures)

    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        out = dict(zip((c[0] for c in CASES), pool.map(run, CASES)))
    return out, before, _checksums(fixtures)


@pytest.mark.parametrize("case", [c[0] for c in CASES])
def test_bad_input_gets_one_error_line_and_exit_2(results, case):
    out, _, _ = results
    proc = out[case]
    ours = [line for line in proc.stderr.splitlines() if line.strip() and not line.startswith(FOREIGN)]
    assert proc.returncode == 2, f"{case}: exit {proc.returncode}\n{proc.stderr[-2000:]}"
    assert len(ours) == 1 and ours[0].startswith("error: "), f"{case}: stderr\n{proc.stderr[-2000:]}"


def test_no_file_that_existed_was_changed(results):
    _, before, after = results
    changed = [str(p) for p, digest in before.items() if after.get(p) != digest]
    assert changed == []

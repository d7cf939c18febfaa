"""The notebook API (lbtrack.track / detect / link / simulate / score / read_run) and the tools users have.

One quick simple channel is simulated through ``lbtrack.simulate`` for the
module; its tracks are compared row for row with ``pipelines.track``'s
files, fed to real trackpy, napari's layout and Parquet.
"""

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import lbtrack
from pipelines.tables import DETECTION_COLUMNS, TRACK_COLUMNS


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    ff = lbtrack.simulate("simple", quick=True, out=tmp_path_factory.mktemp("sim"), progress=False)
    yield ff
    ff.close()


@pytest.fixture(scope="module")
def tracks(sim):
    return lbtrack.track(sim, progress=False, um_per_px=2.0, fps=100.0)


def test_import_loads_no_heavy_library():
    code = "import sys, lbtrack; print(sorted(m for m in ('torch', 'cv2', 'taichi', 'pandas') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_public_name_has_a_docstring():
    for name in lbtrack.__all__:
        obj = getattr(lbtrack, name)
        if name != "__version__":
            assert obj.__doc__ and len(obj.__doc__.strip()) > 20, name


def test_the_frames_file_reads_lazily_with_its_truth_and_events(sim):
    assert len(sim) == sim.frames.shape[0] == 40 and sim.frames[3].dtype == np.uint8
    truth = sim.truth
    assert {"frame", "particle", "x", "y", "box_x", "box_y", "w", "h", "area", "diameter"} <= set(truth)
    assert (truth["particle"] == truth["droplet_id"]).all() and truth["frame"].between(0, 39).all()
    events = sim.events
    assert "birth" in set(events["kind"]) and events["frame"].is_monotonic_increasing
    assert sim.attrs["scenario"] == "simple" and isinstance(sim.attrs["parameters"], dict)
    assert "40 frames of 320x96" in repr(sim)


def test_track_returns_the_rows_pipelines_track_writes(sim, tracks, tmp_path):
    from pipelines.track import main

    assert list(tracks.columns[: len(TRACK_COLUMNS)]) == list(TRACK_COLUMNS)
    assert {"x_um", "y_um", "diameter_um", "area_um2", "t_s", "vx_um_s", "vy_um_s"} <= set(tracks)
    assert tracks.attrs["um_per_px"] == 2.0 and tracks.attrs["detector"]
    assert np.allclose(tracks["x_um"], 2 * tracks["x"]) and np.allclose(tracks["t_s"], tracks["frame"] / 100)
    assert main([str(sim.path), "--out", str(tmp_path), "--no-video", "--no-progress"]) == 0
    written = pd.read_csv(tmp_path / "trajectories.csv")
    assert len(written) == len(tracks) > 50
    for column in TRACK_COLUMNS:
        assert np.allclose(written[column], tracks[column], atol=1e-4, equal_nan=True), column
    assert (tmp_path / "events.csv").read_text().startswith("frame,kind,parents,children,x,y")
    assert (tmp_path / "res_track.txt").exists()
    run = lbtrack.read_run(tmp_path)
    assert list(run.events.columns) == ["frame", "kind", "parents", "children", "x", "y"]
    assert np.allclose(run.tracks[list(TRACK_COLUMNS[:4])], tracks[list(TRACK_COLUMNS[:4])], atol=1e-2)
    assert run.metrics["frames"] == 40 and len(run.detections) >= len(tracks) * 0.9


def test_score_gives_the_pipelines_metrics(sim, tracks):
    s = lbtrack.score(tracks, sim)
    assert 0.4 < s["MOTA"] <= 1 and 0 < s["HOTA"] <= 1 and s["physics"]["centroid_rmse_px"] < 3
    assert lbtrack.score(tracks, sim.path)["MOTA"] == s["MOTA"]  # a path reads the same truth


def test_velocities_are_central_differences_along_each_track(tracks):
    one = tracks[tracks["particle"] == tracks["particle"].value_counts().idxmax()].sort_values("frame")
    x, t = one["x"].to_numpy(), one["frame"].to_numpy(float)
    assert np.allclose(one["vx"], np.gradient(x, t)) and (one["vx"].median() > 0)  # the flow goes to +x
    assert np.allclose(one["vx_um_s"], one["vx"] * 2.0 * 100.0)


def test_trackpy_reads_the_tables(sim, tracks):
    tp = pytest.importorskip("trackpy")
    tp.quiet()
    stubs = tp.filter_stubs(tracks, 5)
    assert 0 < stubs["particle"].nunique() <= tracks["particle"].nunique()
    drift = tp.compute_drift(tracks)
    assert len(drift) and drift["x"].iloc[-1] > 0  # droplets drift with the flow, to +x
    msd = tp.emsd(stubs, mpp=2.0, fps=100.0, max_lagtime=5)
    assert len(msd) and np.all(np.isfinite(msd.to_numpy())) and msd.is_monotonic_increasing
    dets = lbtrack.detect(sim, progress=False)
    assert list(dets.columns) == list(DETECTION_COLUMNS) and np.isfinite(dets["mass"]).all()
    linked = tp.link(dets, search_range=15, memory=1)
    assert 0 < linked["particle"].nunique() <= 3 * tracks["particle"].nunique()


def test_link_from_detections_with_and_without_frames(sim, tracks):
    dets = lbtrack.detect(sim, progress=False)
    with_frames = lbtrack.link(dets, sim, embedder=False, progress=False)
    assert abs(with_frames["particle"].nunique() - tracks["particle"].nunique()) <= 2
    alone = lbtrack.link(dets, progress=False)  # motion only: box centres as positions
    assert alone["mass"].isna().all() and alone["particle"].nunique() >= 1
    centred = (alone["box_x"] + alone["w"] / 2).to_numpy()
    assert np.allclose(alone["x"], centred)
    trackpy_like = dets[["frame", "x", "y"]].assign(size=dets["size"])  # another tool's features
    assert lbtrack.link(trackpy_like, progress=False)["particle"].nunique() >= 1


def test_napari_tracks_and_parquet(tracks, tmp_path):
    data, graph = lbtrack.to_napari_tracks(tracks)
    assert data.shape == (len(tracks), 4) and graph == {}
    assert np.all(np.diff(data[:, 0]) >= 0)  # sorted by track, then time
    same = data[:, 0] == data[0, 0]
    assert np.all(np.diff(data[same, 1]) > 0)
    row = tracks[(tracks["particle"] == data[0, 0]) & (tracks["frame"] == data[0, 1])].iloc[0]
    assert (data[0, 2], data[0, 3]) == (row["y"], row["x"])
    lineage = pd.DataFrame(
        {"particle": [1, 1, 2, 3], "frame": [0, 1, 2, 2], "x": 0.0, "y": 0.0, "parent": [0, 0, 1, 1]}
    )
    assert lbtrack.to_napari_tracks(lineage)[1] == {2: [1], 3: [1]}
    tracks.to_parquet(tmp_path / "t.parquet")
    back = pd.read_parquet(tmp_path / "t.parquet")
    pd.testing.assert_frame_equal(back, tracks)


def test_arrays_lists_and_single_images_are_tracked():
    from vision.detect.synthetic import Droplet, render

    frames = []
    for k in range(6):
        drops = [Droplet(40 + 6 * k + 70 * j, 64, 16, 15, 0.0, np.zeros(4), np.zeros(4)) for j in range(3)]
        frames.append(render(drops, (128, 288), np.random.default_rng(k), noise=1.0)[0])
    df = lbtrack.track(np.stack(frames), progress=False, embedder=False)
    assert df["particle"].nunique() == 3 and df["frame"].nunique() == 6
    listed = lbtrack.track(frames, progress=False, embedder=False)
    pd.testing.assert_frame_equal(listed, df)
    single = lbtrack.track(frames[0], progress=False, embedder=False)  # one image: each droplet its own track
    assert len(single) == 3 and single["particle"].nunique() == 3


BAD_CALLS = [
    ("track", {"um_per_px": -1.0}, "um_per_px: -1.0 is not > 0"),
    ("track", {"um_per_px": math.inf}, "um_per_px: 'inf' is not a finite number"),
    ("track", {"fps": math.nan}, "fps: 'nan' is not a finite number"),
    ("track", {"fps": True}, "fps: True is not a number"),
    ("track", {"droplet_size": "big"}, "droplet_size: 'big' is not a number"),
    ("track", {"droplet_size": 0}, "droplet_size: 0.0 is not > 0"),
    ("track", {"conf": 0}, "conf: 0.0 is not in (0, 1]"),
    ("track", {"conf": 2}, "conf: 2.0 is not in (0, 1]"),
    ("track", {"look": "x"}, "look 'x': expected one of auto, network, segmentation"),
    ("track", {"association": "hungarian"}, "association 'hungarian': expected one of droplet, deepsort"),
    ("track", {"backend": "tpu"}, "backend 'tpu': expected one of torch, onnxruntime, onnxruntime-int8"),
    ("track", {"arch": "tpu"}, "arch 'tpu': expected one of auto, cpu, cuda"),
    ("track", {"weights": "/nonexistent.pt"}, "weights /nonexistent.pt: no such file"),
    ("detect", {"fps": -3}, "fps: -3.0 is not > 0"),
]


@pytest.mark.parametrize("function, keywords, message", BAD_CALLS, ids=[f"{c[0]}-{list(c[1])[0]}" for c in BAD_CALLS])
def test_bad_keywords_raise_one_line(function, keywords, message):
    with pytest.raises(ValueError) as err:
        getattr(lbtrack, function)(np.zeros((2, 32, 32), np.uint8), progress=False, **keywords)
    assert str(err.value) == message


@pytest.mark.parametrize(
    "source, message",
    [
        ({}, "cannot read frames from a dict"),
        (np.zeros((0, 8, 8), np.uint8), "frames must be a non-empty"),
        (np.zeros((2, 8, 8), np.int64), "frame dtype int64 not supported"),
        (np.full((2, 8, 8), 3.0), "float frames must lie in [0, 1]"),
        ([np.zeros((8, 8)), np.zeros((9, 9))], "the frames differ in size"),
        ("/nonexistent/video.avi", "no such file or folder"),
    ],
    ids=["dict", "empty", "int64", "float-range", "ragged-list", "missing-path"],
)
def test_bad_sources_raise_one_line(source, message):
    with pytest.raises(ValueError, match=None) as err:
        lbtrack.track(source, progress=False)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "keywords, message",
    [
        ({"scenario": "spiral"}, "scenario 'spiral': expected one of simple, tapered"),
        ({"frames": 1}, "frames: must be at least 2"),
        ({"frames": 2.5}, "frames: '2.5' is not a number"),
        ({"seed": -1}, "seed: -1 is not >= 0"),
        ({"u_inlet": math.inf}, "u_inlet = 'inf': must be a finite number"),
        ({"A": "strong"}, "A = 'strong': must be a number"),
        ({"bogus": 3}, "bogus: SimpleChannel has no field 'bogus'"),
    ],
    ids=["scenario", "frames-1", "frames-fraction", "seed", "u-inf", "A-text", "unknown-field"],
)
def test_simulate_refuses_bad_parameters_before_writing(keywords, message, tmp_path):
    with pytest.raises(ValueError) as err:
        lbtrack.simulate(out=tmp_path / "new", quick=True, progress=False, **keywords)
    assert str(err.value).startswith(message) and not (tmp_path / "new").exists()


def test_simulate_refuses_unstable_physics_as_a_parameter_error(tmp_path):
    from lbm.errors import ParameterError

    with pytest.raises((ParameterError, ValueError)):
        lbtrack.simulate(out=tmp_path / "new", quick=True, progress=False, u_inlet=0.5)
    assert not (tmp_path / "new" / "frames.h5").exists()


def test_link_score_and_readers_refuse_bad_tables(tmp_path, sim):
    with pytest.raises(ValueError, match="detections need the columns frame, x, y"):
        lbtrack.link(pd.DataFrame({"a": [1]}))
    with pytest.raises(ValueError, match="frame column must hold integers"):
        lbtrack.link(pd.DataFrame({"frame": [-1], "x": [1.0], "y": [1.0], "w": [3.0], "h": [3.0]}))
    with pytest.raises(ValueError, match="positive sizes"):
        lbtrack.link(pd.DataFrame({"frame": [0], "x": [1.0], "y": [1.0], "w": [0.0], "h": [3.0]}))
    with pytest.raises(ValueError, match="lacks the column"):
        lbtrack.score(pd.DataFrame({"frame": [0]}), sim)
    with pytest.raises(ValueError, match="not a run folder"):
        lbtrack.read_run(tmp_path / "missing")
    with pytest.raises(ValueError, match="no tracks.txt"):
        lbtrack.read_run(tmp_path)
    with pytest.raises(ValueError, match="lacks the column"):
        lbtrack.to_napari_tracks(pd.DataFrame({"x": [0]}))


@pytest.mark.parametrize(
    "field, value",
    [
        ("tau_dispersed", math.inf),
        ("tau_continuous", math.inf),
        ("A", math.inf),
        ("A_h", math.inf),
        ("h_min", math.inf),
        ("outlet_rho", math.inf),
        ("outlet_rho", 0.0),
        ("beta", math.nan),
        ("wall_phi", "wet"),
        ("max_velocity", math.inf),
        ("check_every", True),
    ],
)
def test_fluid_parameters_refuse_non_finite_and_non_numbers(field, value):
    from lbm.errors import ParameterError
    from lbm.parameters import FluidParameters

    with pytest.raises(ParameterError, match=f"^{field} = "):
        FluidParameters(**{field: value})


def test_the_commands_share_one_error_handler(capsys):
    from lbtrack.cli_parser import one_line_errors

    @one_line_errors
    def command(exc):
        raise exc

    assert command(FileExistsError(17, "File exists", "/tmp/x")) == 2
    assert command(ValueError("bad\nvalue")) == 2
    assert command(KeyboardInterrupt()) == 130
    assert capsys.readouterr().err.splitlines() == ["error: /tmp/x: file exists", "error: bad value", "interrupted"]
    with pytest.raises(ZeroDivisionError):  # a bug keeps its traceback
        command(ZeroDivisionError("bug"))


def test_an_old_option_spelling_still_works_and_says_its_new_name(capsys):
    from lbtrack.cli_parser import CommandParser
    from vision.options import add_detector_options, add_embedder_option

    p = CommandParser(prog="x")
    add_embedder_option(p)
    add_detector_options(p)
    assert p.parse_args([]).embedder == "on" and p.parse_args(["--embedder", "off"]).embedder == "off"
    args = p.parse_args(["--no-embedder", "--conf", "0.5"])
    assert args.embedder == "off" and args.conf == 0.5
    assert "warning: --no-embedder is now --embedder off" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        p.parse_args(["--conf", "0"])
    from lbm.__main__ import _parser  # the solver's frame count: --n-frames, as the pipelines spell it

    assert _parser().parse_args(["simulate", "simple", "--out", "x", "--n-frames", "7"]).n_frames == 7
    assert _parser().parse_args(["simulate", "simple", "--out", "x", "--frames", "7"]).n_frames == 7
    assert "warning: --frames is now --n-frames" in capsys.readouterr().err


def test_frames_file_events_list_the_droplets_on_each_side(tmp_path):
    from lbm.droplets import TRUTH_DTYPE
    from lbm.framefile import FramesWriter
    from lbm.identity import EVENT_DTYPE

    w = FramesWriter(tmp_path / "f.h5", (8, 8), np.zeros((8, 8), bool), {"scenario": "tapered"})
    events = np.array([(1, b"breakup", 3, b"4,5"), (1, b"merge", 6, b"1,2"), (1, b"exit", 7, b"")], EVENT_DTYPE)
    w.append(np.zeros((8, 8), np.uint8), 0, np.zeros(0, TRUTH_DTYPE), np.zeros(0, EVENT_DTYPE))
    w.append(np.zeros((8, 8), np.uint8), 10, np.zeros(0, TRUTH_DTYPE), events)
    w.close()
    with lbtrack.FramesFile(tmp_path / "f.h5") as ff:
        e = ff.events
    assert e["other_ids"].tolist() == [[4, 5], [1, 2], []] and e["kind"].tolist() == ["breakup", "merge", "exit"]

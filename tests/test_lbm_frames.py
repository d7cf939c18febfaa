"""Frames file: layout, round trip, interruption and bit-identical resume; scenario configs."""

import h5py
import numpy as np
import pytest
from conftest import tiny_channel

from lbm.droplets import TRUTH_DTYPE
from lbm.flowstats import summarize
from lbm.framefile import FramesWriter, read_frames_file
from lbm.identity import EVENT_DTYPE
from lbm.scenarios import TaperedChannel
from lbm.simulate import simulate


def tiny():
    return tiny_channel()


def test_frames_file_round_trip(tmp_path):
    solid = np.zeros((4, 6), bool)
    solid[0] = True
    w = FramesWriter(tmp_path / "f.h5", (4, 6), solid, {"scenario": "x", "steps_per_frame": 5})
    truth = np.zeros(2, TRUTH_DTYPE)
    truth["droplet_id"] = [1, 2]
    truth["cx"] = [1.25, 3.5]
    events = np.array([(0, b"birth", 1, b""), (0, b"birth", 2, b"")], EVENT_DTYPE)
    for k in range(3):
        w.append(np.full((4, 6), k, np.uint8), 5 * k, truth, events if k == 0 else events[:0])
    w.close()
    with read_frames_file(tmp_path / "f.h5") as h:
        assert h["frames"].shape == (3, 4, 6) and h["frames"][2, 0, 0] == 2
        np.testing.assert_array_equal(h["time"][()], [0, 5, 10])
        np.testing.assert_array_equal(h["solid"][()], solid)
        assert len(h["truth"]) == 6 and h["truth"]["cx"][1] == np.float32(3.5)
        assert len(h["events"]) == 2 and h.attrs["scenario"] == "x"
        assert h["frames"].chunks == (1, 4, 6) and h["frames"].compression == "gzip"


def test_not_a_frames_file_is_refused(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    with pytest.raises(ValueError, match="not an HDF5 file"):
        read_frames_file(bad)
    with h5py.File(tmp_path / "empty.h5", "w"):
        pass
    with pytest.raises(ValueError, match="without /frames"):
        read_frames_file(tmp_path / "empty.h5")


def test_interrupted_then_resumed_run_equals_uninterrupted(tmp_path):
    full = simulate(tiny(), tmp_path / "a", progress=False, checkpoint_every=2)
    part = simulate(tiny(), tmp_path / "b", progress=False, checkpoint_every=2, max_frames=3)
    assert part["interrupted"] and part["frames"] == 4
    rest = simulate(tiny(), tmp_path / "b", progress=False, checkpoint_every=2, resume=True)
    assert not rest["interrupted"] and rest["frames"] == full["frames"] == 8
    with h5py.File(tmp_path / "a/frames.h5") as a, h5py.File(tmp_path / "b/frames.h5") as b:
        np.testing.assert_array_equal(a["frames"][()], b["frames"][()])
        np.testing.assert_array_equal(a["time"][()], b["time"][()])
        np.testing.assert_array_equal(a["truth"][()], b["truth"][()])
        np.testing.assert_array_equal(a["events"][()], b["events"][()])
        np.testing.assert_array_equal(a["velocity"][()], b["velocity"][()])
        assert a["truth"].shape[0] > 0  # droplets were produced
        assert a["velocity"].shape[0] == 8 and a["velocity"][:, 0].sum() > 0  # nodes of uncut droplets binned
    stats = summarize(tmp_path / "a/frames.h5")
    assert stats["frames"] == 8 and stats["produced"] >= 1 and stats["merges"] == 0


def test_the_frames_file_names_its_kernel_and_a_resume_on_another_one(tmp_path, monkeypatch):
    from lbm import native_build

    if native_build.load() is None:
        pytest.skip(f"no native kernel here: {native_build.last_error}")
    monkeypatch.delenv("LBTRACK_KERNEL", raising=False)
    first = simulate(tiny(), tmp_path, progress=False, max_frames=2)
    with h5py.File(tmp_path / "frames.h5") as h:
        assert first["kernel"] == h.attrs["kernel"] == "native"
    monkeypatch.setenv("LBTRACK_KERNEL", "taichi")
    rest = simulate(tiny(), tmp_path, progress=False, resume=True)
    with h5py.File(tmp_path / "frames.h5") as h:
        assert rest["kernel"] == "taichi"
        assert h.attrs["kernel"] == f"native to frame {first['frames']}, then taichi"


def test_resume_refuses_another_scenario(tmp_path):
    simulate(tiny(), tmp_path, progress=False, max_frames=1)
    with pytest.raises(ValueError, match="holds scenario"):
        simulate(TaperedChannel.quick(), tmp_path, progress=False, resume=True)


def test_tapered_default_packing_is_dense():
    sc = TaperedChannel()
    assert len(sc.droplet_centres()) >= 40
    assert sc.initial_area_fraction() >= 0.6


def test_ctrl_c_leaves_a_resumable_file(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "lbm", "simulate", "simple", "--quick", "--n-frames", "30", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 120
    while time.time() < deadline:  # wait until a few frames are on disk
        try:
            with h5py.File(out / "frames.h5", "r", locking=False) as h:
                if h["frames"].shape[0] >= 3:
                    break
        except (OSError, KeyError):
            pass
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, text
    assert "interrupted" in text
    with read_frames_file(out / "frames.h5") as h:
        done = h["frames"].shape[0]
        assert 3 <= done < 30
    assert (out / "frames.checkpoint.h5").exists()
    rc = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=180)
    assert rc.returncode == 0, rc.stdout + rc.stderr
    with read_frames_file(out / "frames.h5") as h:
        assert h["frames"].shape[0] == 30
        np.testing.assert_array_equal(h["time"][()], np.arange(30) * 100)

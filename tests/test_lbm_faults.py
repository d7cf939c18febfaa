"""Nothing lost: kills inside checkpoint writes, two simulations of one folder, changed resumes, blow-ups."""

import os
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from conftest import tiny_channel

from lbm.framefile import read_frames_file
from lbm.parameters import validate_inlet_velocity
from lbm.simulate import checkpoint_path, simulate

TESTS = os.path.dirname(os.path.abspath(__file__))


def _child(out, frames=8, kill_at=None):
    """simulate() of the tiny channel in a child process (optionally killed by the fault hook)."""
    code = (
        f"import sys; sys.path.insert(0, {TESTS!r}); from conftest import tiny_channel; "
        f"from lbm.simulate import simulate; "
        f"simulate(tiny_channel({frames}), {str(out)!r}, progress=False, checkpoint_every=2)"
    )
    env = dict(os.environ, **({"LBTRACK_KILL_AT": kill_at} if kill_at else {}))
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


ARRAYS = ("frames", "time", "truth", "events")  # what a resumed run must repeat bit for bit


def _run_arrays(out, frames=8):
    simulate(tiny_channel(frames), out, progress=False, checkpoint_every=2)
    with h5py.File(out / "frames.h5") as h:
        return tuple(h[name][()] for name in ARRAYS)


def _assert_same_arrays(path, expected) -> None:
    with h5py.File(path) as h:
        for name, arrays in zip(ARRAYS, expected):
            np.testing.assert_array_equal(h[name][()], arrays, err_msg=name)


def _killed_by_the_fault_hook(out, kill_at="staged:3") -> None:
    """A child run SIGKILLed at ``kill_at`` (by default once the third checkpoint is staged: the
    resumable checkpoint then holds 4 frames, the file 6)."""
    proc = _child(out, kill_at=kill_at)
    proc.communicate(timeout=300)
    assert proc.returncode == -9  # really killed, mid-write


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    return _run_arrays(tmp_path_factory.mktemp("full"))


KILLED_FRAMES = 24  # the random-instant kills: a run long enough to hold several checkpoints


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    """The arrays of the uninterrupted run of KILLED_FRAMES frames, and how long a child takes
    from its first checkpoint to its end (s; the shorter of two): the window the random kills fall in."""
    windows = []
    for _ in range(2):
        out = tmp_path_factory.mktemp("timed")
        proc = _child(out, frames=KILLED_FRAMES)
        while not (out / "frames.h5").exists() and proc.poll() is None:
            time.sleep(0.01)
        start = time.time()
        proc.communicate(timeout=300)
        assert proc.returncode == 0
        windows.append(time.time() - start)
    return _run_arrays(tmp_path_factory.mktemp("long"), KILLED_FRAMES), min(windows)


@pytest.mark.parametrize("kill_at", ["staged:1", "replaced:1", "staged:3", "replaced:3"])
def test_a_kill_inside_a_checkpoint_write_resumes_to_the_uninterrupted_run(tmp_path, uninterrupted, kill_at):
    _killed_by_the_fault_hook(tmp_path, kill_at)
    if kill_at.endswith(":1"):  # inside the first checkpoint: the file is still frames.h5.partial
        assert not (tmp_path / "frames.h5").exists() and (tmp_path / "frames.h5.partial").exists()
        with pytest.raises(ValueError, match="stopped before its first checkpoint"):
            simulate(tiny_channel(), tmp_path, progress=False, resume=True)
        simulate(tiny_channel(), tmp_path, progress=False, checkpoint_every=2)  # starts again
    else:
        simulate(tiny_channel(), tmp_path, progress=False, checkpoint_every=2, resume=True)
    _assert_same_arrays(tmp_path / "frames.h5", uninterrupted)
    assert checkpoint_path(tmp_path / "frames.h5").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames.checkpoint.h5", "frames.h5", "frames.h5.lock"]


def test_rows_half_written_after_the_checkpoint_are_dropped_unread_on_resume(tmp_path, uninterrupted):
    _killed_by_the_fault_hook(tmp_path)
    path = tmp_path / "frames.h5"
    torn = []
    with h5py.File(path) as h, h5py.File(checkpoint_path(path)) as ck:
        for name in ("truth", "events"):
            kept, rows = int(ck["checkpoint"].attrs[f"{name}_rows"]), h[name].shape[0]
            if rows > kept:  # what a kill inside their write leaves: the rows' bytes garbage
                info, size = h[name].id.get_chunk_info(0), h[name].dtype.itemsize
                assert h[name].compression is None and info.size == h[name].chunks[0] * size
                torn.append((info.byte_offset + kept * size, (rows - kept) * size))
    assert torn, "no rows after the checkpoint: the test tears nothing"
    with open(path, "r+b") as f:
        for offset, n in torn:
            f.seek(offset)
            f.write(b"\xff" * n)
    simulate(tiny_channel(), tmp_path, progress=False, checkpoint_every=2, resume=True)
    _assert_same_arrays(path, uninterrupted)


def test_a_frame_declared_but_not_yet_written_is_dropped_on_resume(tmp_path, uninterrupted):
    # a kill between growing /frames and writing the frame into it (found by random kills:
    # "/frames declares 15 frames ... but does not store them" on resume)
    _killed_by_the_fault_hook(tmp_path)
    with h5py.File(tmp_path / "frames.h5", "r+") as h:
        h["frames"].resize(h["frames"].shape[0] + 1, axis=0)
        assert h["frames"].id.get_num_chunks() < h["frames"].shape[0]
    with pytest.raises(ValueError, match="does not store them"):  # a reader still refuses it
        read_frames_file(tmp_path / "frames.h5").close()
    simulate(tiny_channel(), tmp_path, progress=False, checkpoint_every=2, resume=True)
    _assert_same_arrays(tmp_path / "frames.h5", uninterrupted)


def test_a_checkpoint_that_is_not_the_files_is_refused(tmp_path, uninterrupted):
    # a frames file copied back over a longer run's folder: its checkpoint covers frames it lacks
    _killed_by_the_fault_hook(tmp_path)
    with h5py.File(checkpoint_path(tmp_path / "frames.h5"), "r+") as ck:
        ck["checkpoint"].attrs["frames_done"] = 99
    with pytest.raises(ValueError, match="covers 99 frames.*not its checkpoint"):
        simulate(tiny_channel(), tmp_path, progress=False, checkpoint_every=2, resume=True)
    checkpoint_path(tmp_path / "frames.h5").unlink()
    with pytest.raises(ValueError, match="no checkpoint to resume from"):
        simulate(tiny_channel(), tmp_path, progress=False, checkpoint_every=2, resume=True)


def test_a_second_simulation_of_a_folder_is_refused_and_the_first_file_survives(tmp_path):
    first = _child(tmp_path, frames=40)
    deadline = time.time() + 120
    while not (tmp_path / "frames.h5").exists() and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    with pytest.raises(ValueError, match="another simulation is writing this folder"):
        simulate(tiny_channel(), tmp_path, progress=False, overwrite=True)
    with pytest.raises(ValueError, match="another simulation is writing this folder"):
        simulate(tiny_channel(), tmp_path, progress=False, resume=True)
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err.decode()
    with read_frames_file(tmp_path / "frames.h5") as h:
        assert h["frames"].shape[0] == 40


def test_an_existing_frames_file_is_refused_unless_resumed_or_overwritten(tmp_path):
    simulate(tiny_channel(), tmp_path, progress=False, max_frames=1)
    before = (tmp_path / "frames.h5").read_bytes()
    with pytest.raises(ValueError, match="exists"):
        simulate(tiny_channel(), tmp_path, progress=False)
    assert (tmp_path / "frames.h5").read_bytes() == before


def test_resume_refuses_changed_parameters_and_names_them(tmp_path):
    simulate(tiny_channel(), tmp_path, progress=False, max_frames=1)
    before = (tmp_path / "frames.h5").read_bytes()
    changed = tiny_channel()
    changed.steps_per_frame, changed.A = 50, 0.03
    with pytest.raises(ValueError, match=r"A: 0\.04 -> 0\.03; .*steps_per_frame: 100 -> 50"):
        simulate(changed, tmp_path, progress=False, resume=True)
    assert (tmp_path / "frames.h5").read_bytes() == before


@pytest.mark.parametrize("field, value", [("steps_per_frame", 0), ("steps_per_frame", -10), ("frames", 1)])
def test_a_scenario_that_cannot_run_is_refused_before_anything_is_written(tmp_path, field, value):
    scenario = tiny_channel()
    setattr(scenario, field, value)
    with pytest.raises(ValueError, match=field):
        simulate(scenario, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_the_documented_inlet_limit_holds_in_float32():
    validate_inlet_velocity(np.float32(0.1), 0.0)  # 0.1000000015 once stored in float32


def test_a_blow_up_ends_in_instability_error_not_a_crash(tmp_path):
    # A = 1e6 makes the normal non-finite within a step; the near-contact march used to index with it
    cmd = [sys.executable, "-m", "lbm", "simulate", "simple", "--quick", "--n-frames", "3", "--A", "1e6"]
    out = subprocess.run([*cmd, "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines()[-1].startswith("error: unstable at step")


def _mount_tmpfs(path, size: str) -> bool:
    """A small tmpfs at ``path`` where this process may mount one (root in a sandbox), else False."""
    return (
        subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True
        ).returncode
        == 0
    )


@pytest.mark.parametrize("disk_kind", ["tmpfs", "injected"])
def test_a_full_disk_stops_the_run_between_writes_and_resume_completes_it(
    tmp_path, uninterrupted, monkeypatch, disk_kind
):
    import collections

    import lbtrack.resources

    disk = tmp_path / "disk"
    disk.mkdir()
    # a real small file system: room for a few frames of the tiny channel, not for all
    mounted = disk_kind == "tmpfs" and _mount_tmpfs(disk, "2500k")
    if disk_kind == "tmpfs" and not mounted:
        pytest.skip("no tmpfs can be mounted here (the injected case covers the logic)")
    try:
        if not mounted:  # the disk reports itself full after a few writes
            calls = collections.Counter()
            real = lbtrack.resources.shutil.disk_usage

            def filling(path):
                calls["n"] += 1
                usage = real(path)
                return usage._replace(free=usage.free if calls["n"] < 5 else 0)

            monkeypatch.setattr(lbtrack.resources.shutil, "disk_usage", filling)
        with pytest.raises(ValueError, match=r"stopped at frame \d+; free space, then resume\) needs about"):
            simulate(tiny_channel(), disk / "run", progress=False, checkpoint_every=2)
        with read_frames_file(disk / "run" / "frames.h5") as h:  # readable, with its checkpoint
            assert 1 <= h["frames"].shape[0] < 8
        assert checkpoint_path(disk / "run" / "frames.h5").exists()
        if mounted:
            subprocess.run(["mount", "-o", "remount,size=64m", str(disk)], check=True)
        else:
            monkeypatch.undo()
        simulate(tiny_channel(), disk / "run", progress=False, checkpoint_every=2, resume=True)
        _assert_same_arrays(disk / "run" / "frames.h5", uninterrupted)
    finally:
        if mounted:
            subprocess.run(["umount", str(disk)], capture_output=True)


@pytest.mark.parametrize("seed", range(8))
def test_a_kill_at_a_random_instant_resumes_to_the_uninterrupted_run(tmp_path, long_run, seed):
    rng = np.random.default_rng(seed)
    expected_arrays, window = long_run
    delay = rng.uniform(0.0, 0.7 * window)
    # the window was timed on this machine, whose load changes: a run that ends before its kill is tried
    # again with half the delay (in a new folder), so that a kill always lands inside a run
    for attempt in range(4):
        out = tmp_path / f"attempt{attempt}"
        out.mkdir()
        proc = _child(out, frames=KILLED_FRAMES)
        deadline = time.time() + 120
        while not (out / "frames.h5").exists() and time.time() < deadline:  # named once checkpointed
            time.sleep(0.01)
        # somewhere in the run (stepping, labelling, appending, checkpointing), well before its end
        time.sleep(delay)
        proc.kill()
        proc.communicate(timeout=60)
        if proc.returncode == -9:
            break
        delay /= 2
    assert proc.returncode == -9, "every run ended before its kill: the test killed nothing"
    simulate(tiny_channel(KILLED_FRAMES), out, progress=False, checkpoint_every=2, resume=True)
    _assert_same_arrays(out / "frames.h5", expected_arrays)

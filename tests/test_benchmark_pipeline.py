"""benchmarks.pipeline times detection and tracking on a frames file (it once crashed on in-memory frames)."""

from conftest import tiny_channel

from lbm.simulate import simulate


def test_detect_and_track_are_timed_on_a_small_frames_file(tmp_path):
    from benchmarks.pipeline import measure

    simulate(tiny_channel(), tmp_path, progress=False)
    n, fps = measure(tmp_path / "frames.h5", "onnxruntime-int8", "cpu", repeats=1)
    assert n == 8 and set(fps) == {"detect", "track", "track_plain", "both", "both_plain"}
    assert all(v > 0 for v in fps.values())

"""A batch of frames segmented in worker processes: the same boxes, and the caller's script not run again."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np

from vision.detect import optics
from vision.detect.segment import HYPOTHESES
from vision.detect.segment_look import SegmentationDetector
from vision.detect.segment_workers import close_workers, segment_batch


def _frames():
    return [optics.foam(np.random.default_rng(k), shape=(192, 256))[0] for k in range(3)]


def test_workers_give_the_boxes_the_process_gives():
    detector = SegmentationDetector(HYPOTHESES[0], HYPOTHESES[1:2])
    frames = _frames()
    boxes = segment_batch(detector, frames, 2)
    assert boxes is not None and len(boxes) == 3
    for got, frame in zip(boxes, frames):
        assert np.array_equal(got, detector.one(frame))
    close_workers()


def test_a_script_without_a_main_guard_runs_once(tmp_path):
    # a multiprocessing pool's workers would import this script again (and fail, or run it twice)
    script = tmp_path / "unguarded.py"
    script.write_text(
        textwrap.dedent(
            """
            import numpy as np
            from vision.detect import optics
            from vision.detect.segment import HYPOTHESES
            from vision.detect.segment_look import SegmentationDetector
            print("script ran")
            frames = [optics.foam(np.random.default_rng(k), shape=(128, 128))[0] for k in range(2)]
            print(len(SegmentationDetector(HYPOTHESES[0])(frames)))
            """
        )
    )
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["script", "ran", "2"]


def test_without_workers_the_frames_are_segmented_here(monkeypatch):
    import vision.detect.segment_workers as workers

    def refused(*args, **kwargs):
        raise OSError("no processes here")

    close_workers()
    monkeypatch.setattr(workers.subprocess, "Popen", refused)
    detector = SegmentationDetector(HYPOTHESES[0])
    frames = _frames()[:2]
    assert segment_batch(detector, frames, 2) is None
    assert all(np.array_equal(a, detector.one(f)) for a, f in zip(detector(frames), frames))

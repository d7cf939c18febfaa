"""Kill simulations at random instants and check that each resumes to the uninterrupted run.

    python -m benchmarks.random_kills [--runs 200] [--window 0.9] [--seed 7]

Each run simulates the tests' tiny channel (24 frames, a checkpoint every 2)
in a child process, SIGKILLs it a uniform random time within ``--window``
seconds after its frames file appears (the file is named once its first
checkpoint is in), resumes it here and compares frames, time, truth and
events with an uninterrupted run's, bit for bit. A run that ends before its
kill is not counted. Prints each failure and the totals; exit code 1 if any.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

TESTS = pathlib.Path(__file__).resolve().parents[1] / "tests"
FRAMES = 24
ARRAYS = ("frames", "time", "truth", "events")


def _child(out: pathlib.Path) -> subprocess.Popen:
    code = (
        f"import sys; sys.path.insert(0, {str(TESTS)!r}); from conftest import tiny_channel; "
        f"from lbm.simulate import simulate; "
        f"simulate(tiny_channel({FRAMES}), {str(out)!r}, progress=False, checkpoint_every=2)"
    )
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _arrays(path: pathlib.Path) -> tuple:
    import h5py

    with h5py.File(path, "r") as h:
        return tuple(h[name][()] for name in ARRAYS)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.random_kills", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--window", type=float, default=0.9, help="seconds after the file appears to kill within")
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args(argv)
    sys.path.insert(0, str(TESTS))
    from conftest import tiny_channel

    from lbm.simulate import simulate

    rng = np.random.default_rng(args.seed)
    killed = failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        root = pathlib.Path(tmp)
        simulate(tiny_channel(FRAMES), root / "full", progress=False, checkpoint_every=2)
        expected = _arrays(root / "full" / "frames.h5")
        for k in range(args.runs):
            out = root / f"run{k}"
            out.mkdir()
            proc = _child(out)
            while not (out / "frames.h5").exists() and proc.poll() is None:
                time.sleep(0.002)
            time.sleep(rng.uniform(0.0, args.window))
            proc.kill()
            proc.wait()
            if proc.returncode == -9:
                killed += 1
                try:
                    simulate(tiny_channel(FRAMES), out, progress=False, checkpoint_every=2, resume=True)
                    for name, a, b in zip(ARRAYS, _arrays(out / "frames.h5"), expected):
                        np.testing.assert_array_equal(a, b, err_msg=name)
                except (ValueError, OSError, AssertionError) as exc:
                    failed += 1
                    print(f"run {k}: {str(exc).splitlines()[0]}", flush=True)
            shutil.rmtree(out)
    print(f"{killed} runs killed, {killed - failed} resumed identically, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

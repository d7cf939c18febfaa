"""benchmarks.gpu_wheels: the slimmed Taichi wheel, and what a device call would take along."""

from __future__ import annotations

import pathlib
import subprocess
import zipfile

from benchmarks import gpu_wheels

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_slim_wheel_drops_the_prefix_and_its_record_lines_and_keeps_the_rest(tmp_path):
    wheel = tmp_path / "pkg-1.0-py3-none-any.whl"
    kept = {"pkg/__init__.py": b"x = 1\n", "pkg/_lib/core/mod.so": b"\x7fELF" + bytes(1000)}
    record = "".join(f"{name},sha256=0,1\n" for name in [*kept, "pkg/_lib/c_api/big.so"])
    with zipfile.ZipFile(wheel, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in kept.items():
            z.writestr(name, data)
        z.writestr("pkg/_lib/c_api/big.so", bytes(range(256)) * 4000)
        z.writestr("pkg-1.0.dist-info/RECORD", record)
    saved = gpu_wheels.slim_wheel(wheel, "pkg/_lib/c_api/")
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        assert names == {*kept, "pkg-1.0.dist-info/RECORD"}
        assert all(z.read(name) == data for name, data in kept.items())
        assert "c_api" not in z.read("pkg-1.0.dist-info/RECORD").decode()
    assert saved > 0


def test_travelling_bytes_counts_tracked_and_unignored_files_less_those_aside_plus_the_carried(tmp_path):
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / ".gitignore").write_text("ignored/\n")
    (tmp_path / "tracked.bin").write_bytes(bytes(1000))
    (tmp_path / "aside.bin").write_bytes(bytes(300))
    git("add", ".gitignore", "tracked.bin", "aside.bin")
    (tmp_path / "new.txt").write_bytes(bytes(20))  # untracked, not ignored: it travels
    (tmp_path / "ignored").mkdir()
    (tmp_path / "ignored" / "w.whl").write_bytes(bytes(5000))  # travels only when carried
    base = 1000 + 300 + 20 + len("ignored/\n")
    assert gpu_wheels.travelling_bytes(tmp_path) == base
    assert gpu_wheels.travelling_bytes(tmp_path, aside=["aside.bin"]) == base - 300
    assert gpu_wheels.travelling_bytes(tmp_path, carried=["ignored"]) == base + 5000
    (tmp_path / "aside.bin").unlink()  # moved aside on disk: tracked, but not there to travel
    assert gpu_wheels.travelling_bytes(tmp_path) == base - 300


def test_the_device_check_still_fits_one_call_with_its_wheels():
    """This checkout, less the detector weights the check does not read, plus the wheels gpu.sh needs,
    must stay under the 64 MiB a device call takes along, or the check could not travel at all."""
    tree = gpu_wheels.travelling_bytes(ROOT, aside=gpu_wheels.NOT_NEEDED)
    assert tree + gpu_wheels.WHEELS_BYTES <= gpu_wheels.TRAVEL_LIMIT, (tree, gpu_wheels.WHEELS_BYTES)


def test_every_package_is_pinned_to_this_environment():
    pins = gpu_wheels.pinned()
    assert [p.split("==")[0] for p in pins] == list(gpu_wheels.PACKAGES) and all("==" in p for p in pins)

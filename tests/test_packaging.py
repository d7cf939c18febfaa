"""The package as users install it: one version, models found as package data, the lbtrack command, headless OpenCV.

The non-editable install into a fresh venv, run from another folder, is
``.ci/check_install`` (CI runs it after the tests).
"""

import importlib.metadata
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from lbtrack import __version__
from lbtrack.cli import COMMANDS, main
from vision.models import model_file

ROOT = Path(__file__).resolve().parents[1]


def test_the_version_is_written_once_in_pyproject():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert __version__ == declared == importlib.metadata.version("lbtrack")


def test_every_shipped_model_file_is_package_data():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    patterns = data["vision.models"]
    for name in (
        "yolov3-tiny-droplet.cfg",
        "yolov3-tiny-droplet.pt",
        "yolov3-tiny-paper.pt",
        "droplet_embedder.pt",
        "yolov3-tiny-droplet.json",
    ):
        path = model_file(name)
        assert path.is_file() and path.stat().st_size > 0, name
        assert any(path.match(p) for p in patterns), f"{name} would not be installed"


def test_the_install_brings_headless_opencv_only():
    installed = {d.metadata["Name"].lower() for d in importlib.metadata.distributions()}
    assert "opencv-python-headless" in installed
    assert "opencv-python" not in installed  # needs libGL; TrackEval's metadata would pull it
    import cv2

    library = next(Path(cv2.__file__).parent.glob("cv2*.so"))
    assert "libGL" not in subprocess.run(["ldd", str(library)], capture_output=True, text=True).stdout


def test_lbtrack_command_lists_and_dispatches(capsys):
    assert main(["--help"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in COMMANDS)
    assert main(["--version"]) == 0 and capsys.readouterr().out.strip() == f"lbtrack {__version__}"
    assert main(["nonsense"]) == 2 and "unknown command" in capsys.readouterr().err
    assert main(["run", "sideways"]) == 2 and "simple or tapered" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # the command's own parser answers --help
        main(["track", "--help"])
    assert exc.value.code == 0 and "--arch" in capsys.readouterr().out


def test_console_script_runs_from_another_folder(tmp_path):
    exe = Path(sys.executable).with_name("lbtrack")
    out = subprocess.run(
        [str(exe), "inspect", str(tmp_path / "missing.h5")], capture_output=True, text=True, cwd=tmp_path
    )
    assert out.returncode == 2 and out.stderr.startswith("error:")

"""A crafted .pt file runs no code: every weights and checkpoint path goes through one safe loader."""

import pathlib

import pytest
import torch

from vision.detect.detector import load_model
from vision.detect.training import train
from vision.embed.embedder import Embedder
from vision.weights import WeightsError, load_torch_file


class _Payload:
    """Unpickling this object would create ``marker`` (what an attacker would make run a shell)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (pathlib.Path.touch, (pathlib.Path(self.marker),))


@pytest.fixture
def crafted(tmp_path):
    marker = tmp_path / "code-ran"
    path = tmp_path / "last.pt"
    torch.save({"model": _Payload(marker), "opt": {}, "iter": 0, "history": {}}, path)
    assert not marker.exists()
    return path, marker


def test_the_loader_refuses_a_file_that_would_run_code(crafted):
    path, marker = crafted
    with pytest.raises(WeightsError, match="not a readable weights file"):
        load_torch_file(path)
    assert not marker.exists()


def test_detector_and_embedder_refuse_it(crafted):
    path, marker = crafted
    with pytest.raises(WeightsError):
        load_model(weights=path)
    with pytest.raises(ValueError):
        Embedder(path)
    assert not marker.exists()


def test_training_resume_refuses_it_with_one_line(crafted, tmp_path, capsys):
    from vision.detect.dataset import write_dataset

    path, marker = crafted
    data = write_dataset(tmp_path / "data", 4, progress=False)
    rc = train.main(["--data", str(data), "--out", str(path.parent), "--resume", "--iters", "1", "--arch", "cpu"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("error:") and "last.pt" in err[-1]
    assert not marker.exists()

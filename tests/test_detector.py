"""Detector plumbing: ONNX export parity, padding, input validation (no trained weights needed)."""
import numpy as np
import pytest
import torch

from vision.detector import as_grey, load_model, pad32
from vision.darknet_weights import WeightsError, save_darknet_weights
from vision.export import export_onnx
from vision.train import DEFAULT_CFG
from vision.yolo_model import DarknetModel


def test_onnx_export_matches_pytorch_within_1e4(tmp_path):
    import onnxruntime as ort

    torch.manual_seed(0)
    model = DarknetModel(DEFAULT_CFG).eval()
    path = export_onnx(model, tmp_path / "m.onnx")
    x = torch.rand(2, 3, 128, 192)
    with torch.inference_mode():
        ref = [h.numpy() for h in model(x)]
    got = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"images": x.numpy()})
    for r, g in zip(ref, got):
        assert g.shape == r.shape
        assert np.max(np.abs(g - r)) <= 1e-4 * np.max(np.abs(r))


def test_darknet_weights_round_trip_through_load_model(tmp_path):
    torch.manual_seed(1)
    model = DarknetModel(DEFAULT_CFG)
    save_darknet_weights(model, tmp_path / "m.weights")
    back = load_model(DEFAULT_CFG, tmp_path / "m.weights")
    for a, b in zip(model.state_dict().values(), back.state_dict().values()):
        if a.is_floating_point():
            assert torch.equal(a, b)


def test_missing_and_mismatched_weights(tmp_path):
    with pytest.raises(WeightsError, match="not found"):
        load_model(DEFAULT_CFG, tmp_path / "none.pt")
    torch.save({"bogus": torch.zeros(3)}, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="do not match"):
        load_model(DEFAULT_CFG, tmp_path / "bad.pt")


def test_frames_are_validated_and_padded():
    assert as_grey(np.zeros((5, 7), np.uint8)).shape == (5, 7)
    assert as_grey(np.zeros((5, 7, 3), np.uint8)).shape == (5, 7)
    assert as_grey(np.full((2, 2), 0.5)).tolist() == [[128, 128], [128, 128]]
    with pytest.raises(ValueError, match="dtype"):
        as_grey(np.zeros((5, 7), np.int64))
    with pytest.raises(ValueError, match="shape"):
        as_grey(np.zeros((5, 7, 2), np.uint8))
    p = pad32(np.arange(2 * 250 * 850, dtype=np.uint8).reshape(2, 250, 850) % 200)
    assert p.shape == (2, 256, 864)
    assert np.all(p[:, 250:, :850] == p[:, 249:250, :850])

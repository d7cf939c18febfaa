"""Darknet compatibility: the cfg builder, parameter count, .weights round trip and layout."""

import numpy as np
import pytest
import torch

from vision.detect.darknet_weights import load_darknet_weights, save_darknet_weights
from vision.detect.detector import DEFAULT_CFG
from vision.detect.yolo_model import DarknetModel, count_parameters
from vision.weights import WeightsError

CFG = DEFAULT_CFG

TINY = """
[net]
width=32
height=32
channels=2

[convolutional]
batch_normalize=1
filters=3
size=1
stride=1
pad=1
activation=leaky

[maxpool]
size=2
stride=1

[convolutional]
filters=6
size=1
stride=1
pad=1
activation=linear

[yolo]
mask=0
anchors=10,14
classes=1
"""


def test_shipped_cfg_has_exactly_8669876_parameters():
    model = DarknetModel(CFG)
    assert count_parameters(model) == 8_669_876
    heads = model(torch.zeros(1, 3, 256, 864))
    assert [tuple(h.shape) for h in heads] == [(1, 18, 8, 27), (1, 18, 16, 54)]


def test_weights_write_read_is_bit_exact(tmp_path):
    torch.manual_seed(0)
    a = DarknetModel(CFG)
    for _, bn in a.conv_layers():
        if bn is not None:
            bn.running_mean.uniform_(-1, 1)
            bn.running_var.uniform_(0.5, 2)
    save_darknet_weights(a, tmp_path / "w.weights", seen=12345)
    assert (tmp_path / "w.weights").stat().st_size == 20 + 4 * 8_676_244
    b = DarknetModel(CFG)
    header = load_darknet_weights(b, tmp_path / "w.weights")
    assert header == {"major": 0, "minor": 2, "revision": 5, "seen": 12345}
    for ta, tb in zip(a.state_dict().values(), b.state_dict().values()):
        if ta.is_floating_point():
            assert torch.equal(ta, tb)


def test_hand_built_cfg_loads_known_numbers_into_the_right_tensors(tmp_path):
    model = DarknetModel(TINY)
    # layer 0 (BN): biases 3, scales 3, mean 3, var 3, weights 3x2x1x1; layer 2: biases 6, weights 6x3
    values = np.arange(3 + 3 + 3 + 3 + 6 + 6 + 18, dtype="<f4")
    header = np.array([0, 2, 5], "<i4").tobytes() + np.array([7], "<i8").tobytes()
    (tmp_path / "t.weights").write_bytes(header + values.tobytes())
    load_darknet_weights(model, tmp_path / "t.weights")
    (c0, bn0), (c2, _) = model.conv_layers()
    assert bn0.bias.tolist() == [0, 1, 2] and bn0.weight.tolist() == [3, 4, 5]
    assert bn0.running_mean.tolist() == [6, 7, 8] and bn0.running_var.tolist() == [9, 10, 11]
    assert c0.weight.flatten().tolist() == list(range(12, 18))
    assert c2.bias.tolist() == list(range(18, 24))
    assert c2.weight.flatten().tolist() == list(range(24, 42))


def test_size2_stride1_maxpool_pads_right_and_bottom_by_replication():
    model = DarknetModel(TINY)
    pool = model.layers[1]
    x = torch.tensor([[[[-1.0, -2.0], [-3.0, -4.0]]]])
    y = pool(x)
    # zero padding would give 0 on the right/bottom edge; Darknet keeps the negative values
    assert y.tolist() == [[[[-1.0, -2.0], [-3.0, -4.0]]]]


def test_mismatched_or_corrupt_weights_give_one_clear_error(tmp_path):
    model = DarknetModel(TINY)
    (tmp_path / "short.weights").write_bytes(b"\x00" * 10)
    with pytest.raises(WeightsError, match="too short"):
        load_darknet_weights(model, tmp_path / "short.weights")
    header = np.array([0, 2, 5], "<i4").tobytes() + np.array([0], "<i8").tobytes()
    (tmp_path / "mis.weights").write_bytes(header + np.zeros(5, "<f4").tobytes())
    with pytest.raises(WeightsError, match="mismatch"):
        load_darknet_weights(model, tmp_path / "mis.weights")
    with pytest.raises(WeightsError, match="not found"):
        load_darknet_weights(model, tmp_path / "none.weights")

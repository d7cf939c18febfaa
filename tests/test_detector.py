"""Detector plumbing: ONNX export parity, padding, input validation (no trained weights needed)."""

import numpy as np
import pytest
import torch

from vision.conventions import as_grey, pad_to_multiple
from vision.detect.darknet_weights import save_darknet_weights
from vision.detect.detector import DEFAULT_CFG, load_model
from vision.detect.onnx_export import export_onnx
from vision.detect.yolo_model import DarknetModel
from vision.weights import WeightsError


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
    assert as_grey(np.array([[0, 65535]], np.uint16)).tolist() == [[0, 255]]
    with pytest.raises(ValueError, match="dtype"):
        as_grey(np.zeros((5, 7), np.int64))
    with pytest.raises(ValueError, match="shape"):
        as_grey(np.zeros((5, 7, 2), np.uint8))
    p = pad_to_multiple(np.arange(2 * 250 * 850, dtype=np.uint8).reshape(2, 250, 850) % 200)
    assert p.shape == (2, 256, 864)
    assert np.all(p[:, 250:, :850] == p[:, 249:250, :850])


@pytest.fixture(scope="module")
def synthetic_frames():
    from vision.detect.synthetic import make_image

    pairs = [make_image("emulsion", np.random.default_rng([11, k])) for k in range(6)]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def _pairs(a, b):
    """Best-IoU partner in b of every box of a (IoU per box of a)."""
    from vision.conventions import iou_matrix

    return iou_matrix(a[:, :4], b[:, :4]).max(1) if len(a) and len(b) else np.zeros(len(a))


def test_backends_agree_with_the_shipped_weights(synthetic_frames):
    from vision.detect.detector import Detector

    images, _ = synthetic_frames
    ref = Detector(backend="torch")(images)
    for k, got in enumerate(Detector(backend="onnxruntime")(images)):
        assert len(got) == len(ref[k]) and np.allclose(got, ref[k], atol=1e-2)
    for k, got in enumerate(Detector(backend="onnxruntime-int8")(images)):
        confident = ref[k][ref[k][:, 4] > 0.5]
        # int8 finds the same droplets on every x86 CPU: with 8-bit weights an AVX2-only CPU's
        # saturating int16 pair sums dropped this to 0.84 (vision.detect.quantize says why 7 bits cannot)
        assert np.mean(_pairs(confident, got) >= 0.8) >= 0.95


def test_boxes_are_centred_on_the_droplets(synthetic_frames):
    """Frame pixel centres are integer coordinates: no half-pixel bias against the labels."""
    from vision.conventions import iou_matrix
    from vision.detect.detector import Detector

    images, truths = synthetic_frames
    offsets = []
    for det, truth in zip(Detector(backend="torch")(images), truths):
        if len(det) and len(truth):
            iou = iou_matrix(truth, det[:, :4])
            k = iou.argmax(1)
            ok = iou.max(1) > 0.7
            offsets.append((det[k, :2] + det[k, 2:4] / 2 - truth[:, :2] - truth[:, 2:4] / 2)[ok])
    mean = np.concatenate(offsets).mean(0)
    assert np.all(np.abs(mean) < 0.25), mean


def test_a_droplet_the_frame_cuts_is_boxed_as_far_as_the_frame_shows_it():
    """The network guesses a cut droplet's whole outline, beyond the frame; the box is what the frame holds (as
    the solver's truth and every labelling tool's): a large foam cell's IoU at the edge fell below 0.5 without."""
    from vision.conventions import clipped_to_frame
    from vision.detect import optics
    from vision.detect.detector import CAMERA_WEIGHTS, Detector

    boxes = clipped_to_frame(np.array([[-10.0, 5.0, 30.0, 40.0, 0.9], [90.0, 70.0, 20.0, 60.0, 0.8]]), (100, 100))
    np.testing.assert_allclose(boxes, [[-0.5, 5, 20.5, 40, 0.9], [90, 70, 9.5, 29.5, 0.8]])
    grey, _ = optics.foam(np.random.default_rng([77, 0]), (500, 500), cell=40, film=2, border=5)
    found = Detector(weights=CAMERA_WEIGHTS, backend="onnxruntime")([grey[::2, ::2]])[0]  # cells at its size
    assert len(found) > 50
    assert found[:, :2].min() >= -0.5 and (found[:, :2] + found[:, 2:4]).max() <= 249.5


def test_less_sure_boxes_are_kept_only_where_sized_like_the_sure_ones():
    """Camera frames: a box under the threshold stays where it is the size of the frame's sure boxes (pressed
    droplets of one emulsion), not where it is a plug between droplets (1.5x) or a speck (0.3x), nor where
    the frame's edge cuts it (what it shows of the continuous phase there has any size)."""
    from vision.detect.detector import size_consistent

    sure = [(10.0 * k, 5, 20, 20, 0.9) for k in range(4)]
    unsure = [(100, 5, 18, 18, 0.3), (130, 5, 31, 30, 0.3), (170, 5, 6, 6, 0.3), (200, 5, 22, 21, 0.45)]
    unsure += [(280.5, 5, 19, 20, 0.3), (150, -0.5, 20, 18, 0.3)]  # cut by the right and the top edge
    kept = size_consistent(np.array(sure + unsure, np.float32), 0.5, (100, 300))
    assert sorted(kept[:, 0].tolist()) == [0, 10, 20, 30, 100, 200]
    # too few sure boxes to say what size the droplets are: only the sure ones
    assert len(size_consistent(np.array(sure[:2] + unsure, np.float32), 0.5, (100, 300))) == 2
    assert size_consistent(np.zeros((0, 5), np.float32), 0.5, (100, 300)).shape == (0, 5)

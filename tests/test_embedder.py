"""Appearance embedder: crop extraction, shipped weights, same-droplet pairs closer than different ones."""

import numpy as np
import pytest

from vision.embed.embedder import DEFAULT_WEIGHTS, Embedder, extract_crops
from vision.embed.train import triplet_accuracy


def test_crops_are_centred_resampled_boxes():
    img = np.zeros((60, 80), np.uint8)
    img[20:40, 30:50] = 255  # a 20 x 20 bright square: pixel centres 30..49, box edges 29.5..49.5
    crops = extract_crops(img, np.array([[29.5, 19.5, 20, 20]]), size=26, context=1.3)
    assert crops.shape == (1, 26, 26)
    c = crops[0]
    assert c[13, 13] == pytest.approx(1.0) and c[0, 0] == pytest.approx(0.0)
    assert np.allclose(c, c[::-1, ::-1], atol=1e-6)  # centred: symmetric under 180 degree rotation


def test_crops_refuse_colour_images():
    with pytest.raises(ValueError, match="single-channel"):
        extract_crops(np.zeros((10, 10, 3), np.uint8), np.array([[0, 0, 5, 5]]))


def test_shipped_embedder_ranks_same_droplet_closer_in_95_percent_of_triplets():
    emb = Embedder()
    assert triplet_accuracy(emb.net) >= 0.95


def test_features_are_unit_vectors_of_dimension_128():
    emb = Embedder()
    img = np.random.default_rng(0).integers(0, 255, (100, 120), dtype=np.uint8)
    f = emb(img, np.array([[10, 10, 30, 20], [50, 40, 25, 25]]))
    assert f.shape == (2, 128)
    assert np.allclose(np.linalg.norm(f, axis=1), 1, atol=1e-5)


def test_corrupt_weights_give_one_clear_error(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a readable"):
        Embedder(bad)
    with pytest.raises(ValueError, match="not found"):
        Embedder(tmp_path / "missing.pt")
    assert DEFAULT_WEIGHTS.name == "droplet_embedder.pt"

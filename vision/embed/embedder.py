"""Droplet appearance embedder: a small CNN mapping a crop to a 128-d unit feature.

Crops are cut from the frame around each box (enlarged by CONTEXT, so the
neighbours that frame a droplet in a dense emulsion are part of its
appearance) and resampled bilinearly to CROP x CROP in numpy, all boxes at
once. The network (4 strided convs + batch norm + ReLU, global average pool,
linear, L2 normalisation) costs ~0.7 MMAC per crop.
"""

from __future__ import annotations

import pathlib

import numpy as np
import torch
from torch import nn

from ..models import model_file
from ..weights import load_torch_file, state_dict_of
from .crops import CONTEXT, CROP

FEATURE_DIM = 128
DEFAULT_WEIGHTS = model_file("droplet_embedder.pt")


class EmbedderNet(nn.Module):
    def __init__(self, dim: int = FEATURE_DIM):
        super().__init__()

        def block(i, o):
            return nn.Sequential(
                nn.Conv2d(i, o, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True)
            )

        self.features = nn.Sequential(block(1, 16), block(16, 32), block(32, 64), block(64, 64))
        self.head = nn.Linear(64, dim)

    def forward(self, x):
        x = self.features(x).mean(dim=(2, 3))
        return nn.functional.normalize(self.head(x), dim=1)


def extract_crops(image: np.ndarray, boxes: np.ndarray, size: int = CROP, context: float = CONTEXT) -> np.ndarray:
    """Bilinear crops (M, size, size) in [0, 1] around (x, y, w, h) boxes of a uint8/float image.

    The crop is the square of side context * max(w, h) centred on the box
    (pixel centres at integer coordinates); pixels outside the image read as
    the nearest edge pixel. All boxes are sampled in one ``grid_sample`` call.
    """
    img = np.asarray(image)
    if img.ndim != 2:
        raise ValueError(f"expected a single-channel image (H, W), got shape {img.shape}")
    b = np.asarray(boxes, float).reshape(-1, 4)
    if len(b) == 0:
        return np.zeros((0, size, size), np.float32)
    scale = 255.0 if img.dtype == np.uint8 else 1.0
    H, W = img.shape
    side = context * np.maximum(b[:, 2], b[:, 3])
    cx, cy = b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2
    t = (np.arange(size) + 0.5) / size - 0.5  # sample positions across the crop, in units of side
    xs = cx[:, None] + side[:, None] * t[None]  # (M, size) pixel coordinates
    ys = cy[:, None] + side[:, None] * t[None]
    # grid_sample's normalised coordinates (align_corners=True: -1 and 1 are the edge pixel centres)
    gx = 2 * xs / max(W - 1, 1) - 1
    gy = 2 * ys / max(H - 1, 1) - 1
    grid = np.empty((1, len(b) * size, size, 2), np.float32)
    grid[0, :, :, 0] = np.repeat(gx, size, axis=0)  # x varies along columns
    grid[0, :, :, 1] = np.repeat(gy.reshape(-1, 1), size, axis=1)  # y along rows
    src = torch.from_numpy(np.ascontiguousarray(img, dtype=np.float32))[None, None]
    out = nn.functional.grid_sample(
        src, torch.from_numpy(grid), mode="bilinear", padding_mode="border", align_corners=True
    )
    return (out[0, 0].numpy() / scale).reshape(len(b), size, size)


class Embedder:
    """Callable appearance model: ``features = embedder(image, boxes)`` -> (M, 128) float32."""

    def __init__(self, weights=DEFAULT_WEIGHTS, device: str = "cpu"):
        weights = pathlib.Path(weights)
        if not weights.exists():
            raise ValueError(f"{weights}: embedder weights not found (train with python -m vision.train_embedder)")
        state = state_dict_of(load_torch_file(weights, map_location=device), weights, "droplet embedder")
        self.net = EmbedderNet()
        try:
            self.net.load_state_dict({k: v.float() for k, v in state.items()})
        except RuntimeError:
            raise ValueError(f"{weights}: weights do not match the embedder network") from None
        self.net.eval().to(device)
        # scripted and frozen (batch norm folded into the convolutions): ~1.6x faster on CPU
        self._fast = torch.jit.freeze(torch.jit.script(self.net))
        self.device = device

    @torch.inference_mode()
    def embed_crops(self, crops: np.ndarray) -> np.ndarray:
        if len(crops) == 0:
            return np.zeros((0, FEATURE_DIM), np.float32)
        x = torch.from_numpy(np.ascontiguousarray(crops, np.float32))[:, None].to(self.device)
        return self._fast(x).cpu().numpy()

    def __call__(self, image: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        return self.embed_crops(extract_crops(image, boxes))

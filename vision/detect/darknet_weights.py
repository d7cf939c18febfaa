"""Darknet ``.weights`` files: read into and write from a :class:`DarknetModel`.

Layout (little-endian): int32 major, minor, revision; ``seen`` as int64 when
major*10 + minor >= 2 (else int32); then for every [convolutional] in cfg
order, float32: with batch norm biases (beta), scales (gamma), rolling mean,
rolling variance, weights (OIHW); without: biases, weights.
"""

from __future__ import annotations

import pathlib

import numpy as np
import torch

from ..weights import WeightsError


def _tensors(model):
    for conv, bn in model.conv_layers():
        if bn is not None:
            yield from (bn.bias, bn.weight, bn.running_mean, bn.running_var, conv.weight)
        else:
            yield from (conv.bias, conv.weight)


def expected_floats(model) -> int:
    return sum(t.numel() for t in _tensors(model))


def load_darknet_weights(model, path) -> dict:
    """Fill ``model`` from a .weights file; return the header {major, minor, revision, seen}."""
    path = pathlib.Path(path)
    if not path.exists():
        raise WeightsError(f"{path}: weights file not found")
    raw = path.read_bytes()
    if len(raw) < 16:
        raise WeightsError(f"{path}: too short for a Darknet weights header")
    major, minor, revision = np.frombuffer(raw[:12], "<i4")
    wide = major * 10 + minor >= 2
    seen = int(np.frombuffer(raw[12:20], "<i8")[0]) if wide else int(np.frombuffer(raw[12:16], "<i4")[0])
    body = raw[20:] if wide else raw[16:]
    if len(body) % 4:
        raise WeightsError(f"{path}: corrupt (body is not a whole number of float32)")
    data = np.frombuffer(body, "<f4")
    need = expected_floats(model)
    if len(data) != need:
        raise WeightsError(f"{path}: holds {len(data)} floats but the cfg needs {need} (cfg/weights mismatch)")
    k = 0
    with torch.no_grad():
        for t in _tensors(model):
            n = t.numel()
            t.copy_(torch.from_numpy(data[k : k + n].copy()).view_as(t))
            k += n
    return {"major": int(major), "minor": int(minor), "revision": int(revision), "seen": seen}


def save_darknet_weights(model, path, seen: int = 0, version=(0, 2, 5)) -> None:
    """Write ``model`` as a .weights file Darknet reads (header 0.2.5, int64 seen)."""
    major, minor, revision = version
    parts = [np.array([major, minor, revision], "<i4").tobytes()]
    parts.append(np.array([seen], "<i8" if major * 10 + minor >= 2 else "<i4").tobytes())
    for t in _tensors(model):
        parts.append(t.detach().cpu().numpy().astype("<f4").tobytes())
    pathlib.Path(path).write_bytes(b"".join(parts))

"""Reading weights and checkpoints: one loader for every torch file, which never runs code from it.

``torch.load`` unpickles; with ``weights_only=True`` it accepts only
tensors and plain containers, so a crafted ``.pt`` cannot execute anything.
Every model file, training checkpoint and resume goes through
:func:`load_torch_file`.
"""

from __future__ import annotations

import pathlib


class WeightsError(ValueError):
    """A missing, corrupt, unsafe or mismatched weights file."""


def load_torch_file(path, map_location="cpu"):
    """The content of a torch file (tensors and plain containers only); WeightsError if it cannot be read safely."""
    import torch

    path = pathlib.Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: weights file not found")
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises many types: pickle errors, zip errors, UnpicklingError for unsafe code
        raise WeightsError(f"{path}: not a readable weights file ({type(exc).__name__})") from None


def _kind(value) -> str:
    """What a loaded value is, in words (for the error line)."""
    if isinstance(value, (list, tuple)):
        return f"a {type(value).__name__} of {len(value)} items"
    if isinstance(value, dict):
        return f"a dict of {len(value)} entries"
    name = type(value).__name__
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name}"


def state_dict_of(content, path, network: str) -> dict:
    """The state dict in a loaded torch file (itself, or its ``"model"`` entry, as training checkpoints keep it).

    WeightsError naming what was found when it is not a {name: tensor} mapping of ``network``'s weights.
    """
    import torch

    state = content.get("model", content) if isinstance(content, dict) else content
    if not isinstance(state, dict):
        where = "its 'model' entry is " if isinstance(content, dict) and "model" in content else "it holds "
        raise WeightsError(f"{path}: not {network} weights: {where}{_kind(state)}, not a state dict")
    bad = next(((k, v) for k, v in state.items() if not isinstance(k, str) or not isinstance(v, torch.Tensor)), None)
    if bad is not None:
        raise WeightsError(f"{path}: not {network} weights: entry {bad[0]!r} is {_kind(bad[1])}, not a tensor")
    if not state:
        raise WeightsError(f"{path}: not {network} weights: an empty state dict")
    return state

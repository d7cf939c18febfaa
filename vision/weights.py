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

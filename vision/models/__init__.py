"""The shipped model files: Darknet cfg, weights (float16 .pt), model cards (.json), training curves.

They are package data, found beside this file whether lbtrack runs from a
checkout or from an installed wheel.
"""

from __future__ import annotations

import importlib.resources
import pathlib


def model_file(name: str) -> pathlib.Path:
    """Path of the shipped model file ``name`` (for example ``"yolov3-tiny-droplet.pt"``)."""
    return pathlib.Path(str(importlib.resources.files(__name__) / name))

"""The options every command that runs vision shares: where torch runs and which detector backend.

``--arch`` is the one device option of all CLIs (the solver's CLIs take
Taichi's arches with the same flag); ``--device``, its old name in some of
them, is still accepted. Importing this module imports no torch.
"""

from __future__ import annotations

import argparse

from lbtrack.cli_parser import Renamed

#: what torch can run on; the pipelines add Taichi's vulkan and metal, which mean the CPU for torch
TORCH_ARCHES = ("auto", "cpu", "cuda")
BACKENDS = ("torch", "onnxruntime", "onnxruntime-int8")
#: the fastest on CPU (BENCHMARKS.md)
DEFAULT_BACKEND = "onnxruntime-int8"


def add_arch_option(parser: argparse.ArgumentParser, choices=TORCH_ARCHES, default="auto", what="torch") -> None:
    """``--arch`` (and its hidden old name ``--device``)."""
    parser.add_argument(
        "--arch",
        choices=choices,
        default=default,
        help=f"device for {what}; auto = a GPU when one is found (default {default})",
    )
    parser.add_argument("--device", dest="arch", choices=TORCH_ARCHES, help=argparse.SUPPRESS)


def add_backend_option(parser: argparse.ArgumentParser, default=DEFAULT_BACKEND) -> None:
    parser.add_argument(
        "--backend",
        default=default,
        choices=BACKENDS,
        help=f"detector backend (default {default}; onnxruntime-int8 is the fastest on CPU)",
    )


def torch_device(arch: str) -> str:
    """The torch device for an ``--arch`` value: CUDA when asked for (or auto) and present, else the CPU."""
    if arch not in ("auto", "cuda"):
        return "cpu"
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def add_embedder_option(parser: argparse.ArgumentParser, default: bool = True, why: str = "") -> None:
    """``--embedder on|off`` (DeepSORT's appearance features), the one spelling of every command that tracks;
    ``--no-embedder`` is kept hidden as an old spelling of ``--embedder off``."""
    parser.add_argument(
        "--embedder",
        choices=("on", "off"),
        default="on" if default else "off",
        help=f"DeepSORT's appearance embedder (default {'on' if default else 'off'}{why}); off: motion only",
    )
    parser.add_argument(
        "--no-embedder", dest="embedder", action=Renamed, value="off", new="--embedder off", help=argparse.SUPPRESS
    )


def add_detector_options(
    parser: argparse.ArgumentParser, weights_help: str | None = None, conf_help: str | None = None
) -> None:
    """``--weights``, ``--cfg`` and ``--conf`` of the commands that detect, spelled and checked alike.

    ``conf_help`` given, ``--conf`` defaults to None and the command chooses the threshold (as it says).
    """
    from lbtrack.cli_parser import probability

    parser.add_argument(
        "--weights", help=weights_help or "detector weights (.pt or Darknet .weights; default the shipped model)"
    )
    parser.add_argument("--cfg", help="detector Darknet cfg (default the shipped one)")
    parser.add_argument(
        "--conf",
        type=probability,
        default=None if conf_help else 0.25,
        help=conf_help or "detector confidence threshold (default 0.25)",
    )

"""``lbtrack COMMAND ...``: one entry point for every command; each is also ``python -m ...``.

    lbtrack simulate simple --out runs/simple      python -m lbm simulate ...
    lbtrack inspect runs/simple/frames.h5          python -m lbm inspect ...
    lbtrack demo                                   python -m lbm demo
    lbtrack run simple|tapered [options]           python -m pipelines.simple_channel / tapered_channel
    lbtrack track INPUT --out DIR                  python -m pipelines.track
    lbtrack sweep SWEEP.toml --out DIR             python -m pipelines.sweep
    lbtrack dataset | train | evaluate | export    python -m vision.dataset / train / evaluate / export
    lbtrack finetune LABELLED --out DIR            python -m vision.finetune
    lbtrack train-embedder                         python -m vision.train_embedder

``lbtrack COMMAND --help`` shows the command's own options.
"""

from __future__ import annotations

import importlib
import sys

from . import __version__
from .cli_parser import one_line_errors

# command -> (module with main(argv), what it does); lbm's subcommands keep their own name
COMMANDS = {
    "simulate": ("lbm.__main__", "simulate the simple or tapered channel into DIR/frames.h5"),
    "inspect": ("lbm.__main__", "ground-truth statistics of a frames file"),
    "demo": ("lbm.__main__", "two droplets pressed together, with and without repulsion"),
    "run": ("pipelines.run", "a whole pipeline: simulate, detect, track, validate, report"),
    "track": ("pipelines.track", "detect and track droplets in a frames file, image folder or video"),
    "sweep": ("pipelines.sweep.cli", "a parameter sweep of whole pipeline runs on Dask (SWEEP.toml)"),
    "dataset": ("vision.detect.dataset", "write a synthetic Darknet dataset"),
    "train": ("vision.detect.training.train", "train the YOLOv3-tiny detector"),
    "finetune": ("vision.detect.training.finetune", "fine-tune the detector on your own labelled frames"),
    "evaluate": ("vision.detect.evaluate", "AP@0.5 of the detector"),
    "export": ("vision.detect.export", "export the detector (ONNX, Darknet)"),
    "train-embedder": ("vision.embed.train", "train the appearance embedder"),
}
PIPELINES = {"simple": "simple_channel", "tapered": "tapered_channel"}


def _usage() -> str:
    rows = "\n".join(f"  {name:15s} {what}" for name, (_, what) in COMMANDS.items())
    return f"usage: lbtrack COMMAND [options]   (lbtrack COMMAND --help)\n\ncommands:\n{rows}\n"


@one_line_errors
def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage(), end="")
        return 0 if argv else 2
    if argv[0] == "--version":
        print(f"lbtrack {__version__}")
        return 0
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"error: unknown command {command!r}; one of {', '.join(COMMANDS)} (lbtrack --help)", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[command][0])
    if module.__name__ == "lbm.__main__":
        return module.main([command, *rest]) or 0
    if command == "run":
        if not rest or rest[0] not in PIPELINES:
            print("error: lbtrack run needs simple or tapered (lbtrack run simple --help)", file=sys.stderr)
            return 2
        return module.main(PIPELINES[rest[0]], rest[1:]) or 0
    return module.main(rest) or 0


if __name__ == "__main__":
    raise SystemExit(main())

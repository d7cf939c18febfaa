"""Command line of the solver: ``python -m lbm demo --out DIR``."""
from __future__ import annotations

import argparse
import sys

from .backend import ARCHES


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lbm", description="Colour-gradient lattice Boltzmann solver for emulsions.")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="two droplets pressed together, with and without near-contact repulsion",
                       description="Two droplets pressed together, with and without near-contact repulsion; "
                                   "writes DIR/two_droplets.png.")
    d.add_argument("--out", default="runs/demo", help="output folder (default: runs/demo)")
    d.add_argument("--steps", type=int, default=5000, help="time steps per run (default: 5000)")
    d.add_argument("--arch", default="cpu", choices=ARCHES, help="Taichi arch (default: cpu)")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "demo":
            from . import demo

            if args.steps < 400:
                raise ValueError("--steps must be at least 400")
            demo.main(args.out, steps=args.steps, arch=args.arch)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

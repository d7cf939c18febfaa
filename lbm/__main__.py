"""Command line of the solver: ``python -m lbm simulate|inspect|demo`` (``--help`` on each)."""

from __future__ import annotations

import argparse
import pathlib
import sys

from lbtrack.cli_parser import CommandParser, Renamed, finite_float, positive_int

from .backend import ARCHES
from .errors import InstabilityError, ParameterError


def _parser() -> argparse.ArgumentParser:
    p = CommandParser(prog="python -m lbm", description="Colour-gradient lattice Boltzmann solver for emulsions.")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser(
        "demo",
        help="two droplets pressed together, with and without near-contact repulsion",
        description="Two droplets pressed together, with and without near-contact repulsion; "
        "writes DIR/two_droplets.png.",
    )
    d.add_argument("--out", default="runs/demo", help="output folder (default: runs/demo)")
    d.add_argument("--steps", type=positive_int, default=5000, help="time steps per run (default: 5000)")
    d.add_argument("--arch", default="cpu", choices=ARCHES, help="Taichi arch (default: cpu)")
    m = sub.add_parser(
        "simulate",
        help="simulate the simple or tapered channel into DIR/frames.h5",
        description="Simulate a channel flow; writes DIR/frames.h5 (frames, exact droplet ground "
        "truth, events). Ctrl-C stops cleanly; --resume continues.",
    )
    m.add_argument("scenario", choices=("simple", "tapered"))
    m.add_argument("--out", required=True, help="output folder")
    m.add_argument("--n-frames", type=positive_int, help="number of frames (default: the scenario's)")
    # the pipelines' --frames is a frames file: one name per concept, the old spelling hidden for a release
    m.add_argument(
        "--frames", dest="n_frames", type=positive_int, action=Renamed, new="--n-frames", help=argparse.SUPPRESS
    )
    m.add_argument("--steps-per-frame", type=positive_int, help="time steps between frames (default: the scenario's)")
    m.add_argument("--quick", action="store_true", help="small, fast variant (tests and demos)")
    m.add_argument("--resume", action="store_true", help="continue DIR/frames.h5 from its checkpoint")
    m.add_argument("--save-phase", action="store_true", help="also store the phase field (float16)")
    m.add_argument("--seed", type=int, default=0, help="seed of the initial packing jitter (default 0)")
    m.add_argument("--u-inlet", type=finite_float, help="inlet velocity, lu/ts")
    m.add_argument("--A", type=finite_float, help="surface-tension amplitude A (sigma = 2/9 A tau)")
    m.add_argument("--A-h", type=finite_float, help="near-contact repulsion strength")
    m.add_argument("--arch", default="cpu", choices=ARCHES, help="Taichi arch (default: cpu)")
    i = sub.add_parser(
        "inspect",
        help="print ground-truth statistics of a frames file",
        description="Droplet counts, size spread, aspect ratios and events of a frames file.",
    )
    i.add_argument("file", help="frames.h5")
    return p


def _simulate(args):

    from .scenarios import SCENARIOS
    from .simulate import simulate

    cls = SCENARIOS[args.scenario]
    knobs = {"seed": args.seed}
    for flag, field in (
        ("n_frames", "frames"),
        ("steps_per_frame", "steps_per_frame"),
        ("u_inlet", "u_inlet"),
        ("A", "A"),
        ("A_h", "A_h"),
    ):
        if getattr(args, flag) is not None:
            knobs[field] = getattr(args, flag)
    if knobs.get("frames", 2) < 2:
        raise ValueError("--n-frames must be at least 2")
    scenario = cls.quick(**knobs) if args.quick else cls(**knobs)
    scenario.params()  # validate before anything is written
    if not args.resume and (pathlib.Path(args.out) / "frames.h5").exists():
        raise ValueError(f"{args.out}/frames.h5 exists: use --resume to continue it, or another --out")
    summary = simulate(scenario, args.out, arch=args.arch, resume=args.resume, save_phase=args.save_phase)
    state = "interrupted (continue with --resume)" if summary["interrupted"] else "done"
    print(
        f"{state}: {summary['frames']} frames, {summary['truth_rows']} droplet rows, "
        f"arch {summary['arch']} ({summary['kernel']} kernel), "
        f"{summary['wall_s']:.0f} s, {summary['mlups']:.1f} MLUPS -> {summary['path']}"
    )
    return 130 if summary["interrupted"] else 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "demo":
            from . import demo

            if args.steps < 400:
                raise ValueError("--steps must be at least 400")
            demo.main(args.out, steps=args.steps, arch=args.arch)
        elif args.command == "simulate":
            return _simulate(args)
        elif args.command == "inspect":
            from .flowstats import format_summary, summarize

            print(format_summary(summarize(args.file)))
    except (ValueError, OSError, MemoryError, ParameterError, InstabilityError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

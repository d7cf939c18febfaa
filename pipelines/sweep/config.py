"""SWEEP.toml: a base scenario, what to vary, what to keep; read into one :class:`Point` per run.

The file::

    [sweep]
    pipeline = "simple_channel"   # or "tapered_channel"
    quick = true                  # the scenario's quick variant (small domain, few frames)
    keep = "results"              # "everything", or "results": tracks, metrics, report; frames.h5 deleted

    [fixed]                       # the same at every point
    frames = 30
    video = false

    [grid]                        # every combination of these lists
    u_inlet = [0.03, 0.05]
    seed = [1, 2]

    [[point]]                     # and/or single points (each one table)
    u_inlet = 0.04
    A = 0.03

A key of ``[fixed]``, ``[grid]`` and ``[[point]]`` is either a field of the
scenario dataclass (``lbm.scenarios``: ``u_inlet``, ``A``, ``A_h``,
``tau_dispersed``, ``taper_length``, ``seed``, ``frames``, ...) or one of the
pipeline options in :data:`OPTIONS`. Every error names the file and the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import pathlib
import re

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from lbm.scenarios import SCENARIOS

from ..run import SPECS, scenario_value

PIPELINES = {name: spec.scenario for name, spec in SPECS.items()}  # pipeline -> lbm.scenarios key
KEEP = ("everything", "results")

# Pipeline options a point may set: name -> what it takes
OPTIONS = {
    "embedder": "true/false: DeepSORT's appearance embedder (default: the pipeline's)",
    "conf": "detector confidence threshold in (0, 1]",
    "backend": "detector backend: onnxruntime-int8, onnxruntime or torch",
    "weights": "detector weights file (.pt or .weights)",
    "cfg": "detector Darknet cfg file",
    "video": "true/false: write video.mp4 (default false in a sweep)",
    "ablations": "true/false: the report's ablation runs (default false in a sweep)",
}
BACKENDS = ("onnxruntime-int8", "onnxruntime", "torch")


class SweepError(ValueError):
    """A SWEEP.toml that cannot run; the message names the file and the key."""


@dataclasses.dataclass(frozen=True)
class Point:
    """One run of the sweep: the varied parameters and everything else it needs."""

    name: str  # folder name, made from the varied parameters
    varied: dict  # the parameters that make this point (sweep.csv's columns)
    pipeline: str  # pipelines.run SPECS key
    quick: bool
    scenario: dict  # scenario field -> value (fixed and varied)
    options: dict  # pipeline option -> value (fixed and varied)
    keep: str

    def config(self) -> dict:
        """Everything that defines the point's results (a finished point is reused only if it matches)."""
        return {"pipeline": self.pipeline, "quick": self.quick, "scenario": self.scenario, "options": self.options}

    def argv(self) -> list[str]:
        """Command-line arguments of ``python -m pipelines.<pipeline>`` for this point (without --out)."""
        out = ["--quick"] if self.quick else []
        for key, value in sorted(self.scenario.items()):
            out += ["--set", f"{key}={value!r}" if isinstance(value, float) else f"{key}={value}"]
        o = self.options
        if "embedder" in o:
            out += ["--embedder", "on" if o["embedder"] else "off"]
        for key in ("conf", "backend", "weights", "cfg"):
            if key in o:
                out += [f"--{key}", str(o[key])]
        if not o.get("video", False):
            out.append("--no-video")
        if not o.get("ablations", False):
            out.append("--no-ablations")
        return out


@dataclasses.dataclass(frozen=True)
class Sweep:
    path: pathlib.Path
    pipeline: str
    quick: bool
    keep: str
    points: list  # of Point

    @property
    def varied_keys(self) -> list[str]:
        keys = []
        for p in self.points:
            keys += [k for k in p.varied if k not in keys]
        return keys


def load_sweep(path) -> Sweep:
    """Read and check ``path``; SweepError (one line, naming the key) for anything that cannot run."""
    path = pathlib.Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"{path}: cannot read it ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: not valid TOML ({exc})") from None
    where = str(path)
    unknown = set(doc) - {"sweep", "fixed", "grid", "point"}
    if unknown:
        raise SweepError(f"{where}: unknown table [{sorted(unknown)[0]}] (tables: sweep, fixed, grid, point)")
    head = _table(doc, "sweep", where)
    extra = set(head) - {"pipeline", "quick", "keep"}
    if extra:
        raise SweepError(f"{where}: [sweep] has no key {sorted(extra)[0]!r} (keys: pipeline, quick, keep)")
    pipeline = head.get("pipeline")
    if pipeline not in PIPELINES:
        raise SweepError(f"{where}: [sweep] pipeline = {pipeline!r}: choose one of {', '.join(PIPELINES)}")
    quick = head.get("quick", False)
    if not isinstance(quick, bool):
        raise SweepError(f"{where}: [sweep] quick = {quick!r}: must be true or false")
    keep = head.get("keep", "results")
    if keep not in KEEP:
        raise SweepError(f"{where}: [sweep] keep = {keep!r}: choose one of {', '.join(KEEP)}")
    cls = SCENARIOS[PIPELINES[pipeline]]

    base = path.parent
    fixed = _checked(cls, _table(doc, "fixed", where), f"{where}: [fixed]", base)
    grid = _table(doc, "grid", where)
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"{where}: [grid] {key} = {values!r}: must be a non-empty list of values")
    grid_points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())] if grid else []
    listed = doc.get("point", [])
    if not isinstance(listed, list) or not all(isinstance(p, dict) for p in listed):
        raise SweepError(f"{where}: point must be an array of tables ([[point]])")
    varied = [(f"{where}: [grid]", p) for p in grid_points]
    varied += [(f"{where}: [[point]] number {i + 1}", p) for i, p in enumerate(listed)]
    if not varied:
        raise SweepError(f"{where}: nothing to run: add a [grid] or a [[point]]")

    points, names = [], {}
    for what, raw in varied:
        values = _checked(cls, raw, what, base)
        both = set(values) & set(fixed)
        if both:
            raise SweepError(f"{what}: {sorted(both)[0]} is also in [fixed]: set it in one place")
        merged = fixed | values
        point = Point(
            name=point_name(values),
            varied=values,
            pipeline=pipeline,
            quick=quick,
            scenario={k: v for k, v in merged.items() if k not in OPTIONS},
            options={k: v for k, v in merged.items() if k in OPTIONS},
            keep=keep,
        )
        if point.name in names:
            raise SweepError(f"{what}: the same point as {names[point.name]} ({point.name})")
        names[point.name] = what
        points.append(point)
    return Sweep(path, pipeline, quick, keep, points)


def _table(doc: dict, key: str, where: str) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise SweepError(f"{where}: {key} must be a table ([{key}])")
    return value


def _checked(cls, values: dict, what: str, base: pathlib.Path) -> dict:
    """The values of one table, each checked and typed as its scenario field or pipeline option (files
    relative to the SWEEP.toml's folder)."""
    fields = [f.name for f in dataclasses.fields(cls)]
    out = {}
    for key, value in values.items():
        if key in OPTIONS:
            out[key] = _option(key, value, what, base)
        elif key in fields:
            try:
                out[key] = scenario_value(cls, key, value)
            except ValueError as exc:
                raise SweepError(f"{what}: {exc}") from None
        else:
            raise SweepError(
                f"{what}: unknown key {key!r}: not a field of {cls.__name__} ({', '.join(fields)}) "
                f"nor a pipeline option ({', '.join(OPTIONS)})"
            )
    return out


def _option(key: str, value, what: str, base: pathlib.Path):
    if key in ("embedder", "video", "ablations"):
        if not isinstance(value, bool):
            raise SweepError(f"{what}: {key} = {value!r}: must be true or false")
    elif key == "conf":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
            raise SweepError(f"{what}: conf = {value!r}: must be a number in (0, 1]")
        value = float(value)
    elif key == "backend":
        if value not in BACKENDS:
            raise SweepError(f"{what}: backend = {value!r}: choose one of {', '.join(BACKENDS)}")
    else:
        if not isinstance(value, str) or not (base / value).is_file():
            raise SweepError(f"{what}: {key} = {value!r}: not a file")
        value = str((base / value).resolve())
    return value


def point_name(varied: dict) -> str:
    """A folder name from the varied parameters, ``u_inlet-0.03_seed-1``; long ones end in a hash."""

    def text(v):
        if isinstance(v, bool):
            return "on" if v else "off"
        return re.sub(r"[^A-Za-z0-9.+-]", "", repr(v) if isinstance(v, float) else str(v))

    name = "_".join(f"{k}-{text(v)}" for k, v in varied.items()) or "base"
    if len(name) > 80:
        digest = hashlib.sha1(json.dumps(varied, sort_keys=True).encode()).hexdigest()[:10]
        name = f"{name[:69]}-{digest}"
    return name

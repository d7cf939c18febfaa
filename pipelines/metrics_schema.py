"""The schema of a run's numbers, ``metrics.json``: what ``pipelines.run`` writes and every reader expects.

Readers (the report, the sweep, ``lbtrack.read_run``) take the file through
:func:`read_metrics`, so a renamed or missing key fails on reading with one
line naming it, not deep in a figure or a sweep table. ``schema_version``
says which layout a file has; files written before it existed are version 1.
"""

from __future__ import annotations

import json
import pathlib
import types
import typing
from typing import TypedDict

#: the layout this code writes and reads; 1: the files before the schema (no ``schema_version``);
#: 3 added ``physics.sizes``; 4 ``physics.velocity`` and ``physics.events_along``
SCHEMA_VERSION = 4


class Arch(TypedDict):
    lbm: str
    lbm_kernel: str
    detector: str
    tracker: str


class Detection(TypedDict):
    ap50: float | None
    boxes: int
    recall_by_shape: dict


class Speed(TypedDict):
    detect_fps: float
    track_fps: float
    embed_s: float
    tracker_s: float
    detect_s: float
    detect_track_fps: float
    lbm_mlups: float | None


class Tracking(TypedDict):
    HOTA: float
    MOTA: float
    IDF1: float
    IDSW: int


class Physics(TypedDict):
    centroid_rmse_px: float | None
    breakup: dict
    events: dict
    sizes: dict
    velocity: dict  # {} where the frames file holds no binned velocity (simulated before 2026-12-24)
    events_along: dict


# "pass" is a keyword: the functional form
Metrics = TypedDict(
    "Metrics",
    {
        "schema_version": int,
        "scenario": str,
        "created": str,
        "machine": str,
        "frames": int,
        "shape": list,
        "frames_file": str,
        "scenario_config": dict,
        "embedder": bool,
        "association": str,
        "arch": Arch,
        "simulation": dict,
        "detection": Detection,
        "tracking": Tracking,
        "physics": Physics,
        "ground_truth_flicker": dict,
        "ablations": dict,
        "robustness": list,
        "speed": Speed,
        "targets": dict,
        "target_table": list,
        "pass": dict,
    },
)


def _accepts(kind, value) -> bool:
    """Whether ``value`` (decoded JSON) fits the annotation ``kind`` (an int passes for a float)."""
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        return any(_accepts(k, value) for k in typing.get_args(kind))
    if kind is type(None):
        return value is None
    if kind is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(kind, type) and issubclass(kind, dict) and hasattr(kind, "__annotations__"):
        return isinstance(value, dict)
    return isinstance(value, kind)


def _check(section: dict, schema, where: str, path: str) -> None:
    for key, kind in typing.get_type_hints(schema).items():
        name = f"{path}{key}"
        if key not in section:
            raise ValueError(f"{where}: metrics.json has no {name!r} (schema version {SCHEMA_VERSION})")
        if not _accepts(kind, section[key]):
            found = type(section[key]).__name__
            raise ValueError(f"{where}: metrics.json's {name!r} is a {found}, not what the schema says ({kind})")
        if isinstance(kind, type) and issubclass(kind, dict) and hasattr(kind, "__annotations__"):
            _check(section[key], kind, where, f"{name}.")


def check_metrics(m: dict, where: str = "metrics") -> dict:
    """``m`` if it has the layout of SCHEMA_VERSION; ValueError with one line naming the version or the key."""
    if not isinstance(m, dict):
        raise ValueError(f"{where}: metrics.json holds a {type(m).__name__}, not an object")
    version = m.get("schema_version", 1)
    if version != SCHEMA_VERSION:
        raise ValueError(
            f"{where}: metrics.json of schema version {version}; this lbtrack reads version {SCHEMA_VERSION} "
            "(rerun the pipeline to rewrite it)"
        )
    _check(m, Metrics, where, "")
    return m


def read_metrics(path) -> dict:
    """A run's metrics.json, checked (:func:`check_metrics`)."""
    path = pathlib.Path(path)
    try:
        m = json.loads(path.read_text())
    except ValueError:
        raise ValueError(f"{path}: not JSON") from None
    return check_metrics(m, str(path))

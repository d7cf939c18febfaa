"""Taichi initialisation: one place that picks the arch and reports it.

Taichi falls back to the CPU silently when a requested GPU backend is not
available; :func:`init` returns the arch that actually runs so callers can
print it.
"""

from __future__ import annotations

import os
import sys

from lbtrack.resources import cpu_threads

ARCHES = ("auto", "cpu", "cuda", "vulkan", "metal")
_state: dict = {"arch": None, "precision": None}


def init(arch: str = "cpu", precision: str = "f32") -> str:
    """Initialise Taichi once per process and return the arch name in use.

    Parameters
    ----------
    arch : {"auto", "cpu", "cuda", "vulkan", "metal"}
        "auto" tries the GPU backends first, then the CPU.
    precision : {"f32", "f64"}
        Floating-point type of the lattice (float32 by default).
    """
    if arch not in ARCHES:
        raise ValueError(f"unknown arch {arch!r}; choose one of {', '.join(ARCHES)}")
    if precision not in ("f32", "f64"):
        raise ValueError(f"precision must be 'f32' or 'f64', not {precision!r}")
    import taichi as ti  # here, so that importing this module does not start Taichi

    if _state["arch"] is not None:
        if precision != _state["precision"]:
            raise RuntimeError(f"Taichi already runs with {_state['precision']}; one precision per process")
        return _state["arch"]
    # "auto" tries the GPU backends one by one (each falls back to the CPU when absent);
    # not ti.gpu, whose OpenGL probe crashes the process on headless machines without a driver
    candidates = {
        "auto": [ti.cuda, ti.vulkan] + ([ti.metal] if sys.platform == "darwin" else []),
        "cpu": [ti.cpu],
        "cuda": [ti.cuda],
        "vulkan": [ti.vulkan],
        "metal": [ti.metal],
    }[arch]
    threads = cpu_threads()
    kwargs = {"cpu_max_num_threads": threads} if threads else {}
    if os.environ.get("LBTRACK_PROFILE"):
        kwargs["kernel_profiler"] = True  # ti.profiler.print_kernel_profiler_info()
    for requested in candidates:
        ti.init(
            arch=requested,
            default_fp=ti.f32 if precision == "f32" else ti.f64,
            random_seed=0,
            log_level=ti.WARN,
            offline_cache=True,
            **kwargs,
        )
        if ti.lang.impl.current_cfg().arch not in (ti.x64, ti.arm64):
            break
    used = ti.lang.impl.current_cfg().arch
    _state["arch"] = str(used).split(".")[-1].replace("x64", "cpu").replace("arm64", "cpu")
    _state["precision"] = precision
    return _state["arch"]


def current_arch() -> str | None:
    """The arch Taichi runs on, or None before :func:`init`."""
    return _state["arch"]


def real_type():
    """Taichi float type of the lattice fields."""
    import taichi as ti

    return ti.f32 if (_state["precision"] or "f32") == "f32" else ti.f64

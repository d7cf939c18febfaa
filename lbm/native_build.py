"""Compile ``native_step.c`` at first use with the machine's C compiler, as pystencils does.

The library is built for this CPU (``-march=native``) with OpenMP and
cached under ``~/.cache/lbtrack/native`` (``LBTRACK_CACHE`` overrides the
folder), keyed by a hash of the source, the constants, the flags and the
compiler, so an edit or another machine sharing a home folder rebuilds.
``LBTRACK_NATIVE_FLAGS`` appends compile flags (``-mno-avx512f``: the
kernel an AVX2-only CPU of this generation would run).
Each new build removes the builds of the same library older than
STALE_DAYS, so the cache does not grow by one with every upgrade.
The build writes to a temporary name and renames it into place, so
concurrent processes (a sweep's workers) never load a half-written file.

No compiler, or a failed build: :func:`load` returns None and says why in
:data:`last_error`; the solver then falls back to its Taichi kernels.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import pathlib
import platform
import shutil
import subprocess
import tempfile
import time

from .kernels import FLUID, INLET, MASS_SCALE, OUTLET, SOLID
from .lattice import CX, CY, INV_NORM, B, W
from .native_lattice import c_member_offsets, parameter_members
from .node_codegen import with_formulas

SOURCE = pathlib.Path(__file__).with_name("native_step.c")
#: compile: -ffast-math without -ffinite-math-only (the near-contact march tests its normal for NaN)
FLAGS = ("-O3", "-march=native", "-mprefer-vector-width=512", "-ffast-math", "-fno-finite-math-only", "-fopenmp")
FLAGS += ("-fPIC",)
#: GCC only: its scheduler before register allocation, register pressure in mind (off by default on x86). The
#: collision's loop body is a few hundred instructions long, longer than the CPU's reorder window, so the order
#: the compiler gives it is the order it runs in: 1.06-1.08x on the AMD EPYC Zen 4 (BENCHMARKS.md)
GCC_FLAGS = ("-fschedule-insns", "-fsched-pressure")
#: link, without -ffast-math: linked with it, gcc adds crtfastmath.o, whose constructor would switch the
#: loading thread (Python's) to flushing denormals, changing numpy's arithmetic in the whole process
LINK_FLAGS = ("-shared", "-fopenmp")
CACHE_ENV = "LBTRACK_CACHE"
#: extra compile flags, appended (so they override): e.g. "-mno-avx512f" builds this machine's kernel as an
#: AVX2-only CPU of the same generation runs it, to time that path where no such CPU is at hand
FLAGS_ENV = "LBTRACK_NATIVE_FLAGS"
#: builds of a library this old (days since they were built) go when another build of it is made
STALE_DAYS = 30
last_error: str | None = None
_loaded: dict[str, ctypes.CDLL | None] = {}


def cache_folder() -> pathlib.Path:
    root = os.environ.get(CACHE_ENV)
    return (pathlib.Path(root) if root else pathlib.Path.home() / ".cache" / "lbtrack") / "native"


def compiler() -> str | None:
    """The C compiler to use: ``$CC``, else cc, gcc or clang on the PATH."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def preamble(precision: str) -> str:
    """The #defines ``native_step.c`` expects: the lattice constants, REAL, the node kinds and the step's
    parameters as struct members (from node_model.STEP_PARAMETERS, as the ctypes mirror is)."""
    real = {"f32": "float", "f64": "double"}[precision]
    suffix = "f" if precision == "f32" else ""

    def listed(values, real=False):
        return ", ".join(f"{float(v)!r}{suffix}" if real else str(v) for v in values)

    maths = ("sqrtf", "fabsf", "roundf") if precision == "f32" else ("sqrt", "fabs", "round")
    lines = [
        f"#define REAL {real}",
        f"#define REAL_BYTES {4 if precision == 'f32' else 8}",
        *(f"#define {k} {v}" for k, v in zip(("SQRT", "FABS", "ROUND"), maths)),
        f"#define CX {listed(CX)}",
        f"#define CY {listed(CY)}",
        f"#define W {listed(W, True)}",
        f"#define B {listed(B, True)}",
        f"#define INV_NORM {listed(INV_NORM, True)}",
        f"#define MASS_SCALE {MASS_SCALE!r}f",
        *(
            f"#define KIND_{k} {v}"
            for k, v in (("FLUID", FLUID), ("SOLID", SOLID), ("INLET", INLET), ("OUTLET", OUTLET))
        ),
        f"#define STEP_PARAMETER_MEMBERS {parameter_members()}",
    ]
    return "\n".join(lines) + "\n"


def _version(cc: str) -> str:
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return ""


def kernel_source() -> str:
    """native_step.c with lbm.node_model's formulas translated in (lbm.node_codegen), before its preamble."""
    return with_formulas(SOURCE.read_text())


def build(precision: str = "f32") -> pathlib.Path:
    """Path of the compiled library for ``precision``, building it if needed (RuntimeError on failure)."""
    return compile_library(preamble(precision) + kernel_source() + c_member_offsets(), f"native_step-{precision}")


def compile_library(source: str, name: str) -> pathlib.Path:
    """Path of C ``source`` compiled into a shared library (the flags above) as ``name-<hash>.so`` in the
    cache, building it if needed; RuntimeError naming the compiler's first error on failure."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC, or install gcc or clang)")
    version = _version(cc)
    flags = FLAGS + (() if "clang" in version.lower() else GCC_FLAGS) + tuple(os.environ.get(FLAGS_ENV, "").split())
    key = hashlib.sha256(
        "\0".join([source, *flags, *LINK_FLAGS, cc, version, platform.machine()]).encode()
    ).hexdigest()[:16]
    target = cache_folder() / f"{name}-{key}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        c_file = pathlib.Path(tmp) / f"{name}.c"
        c_file.write_text(source)
        out = pathlib.Path(tmp) / target.name
        obj = c_file.with_suffix(".o")
        done = subprocess.run([cc, *flags, "-c", str(c_file), "-o", str(obj)], capture_output=True, text=True)
        if done.returncode == 0:
            done = subprocess.run([cc, *LINK_FLAGS, str(obj), "-o", str(out), "-lm"], capture_output=True, text=True)
        if done.returncode != 0:
            lines = (done.stderr or done.stdout).strip().splitlines() or ["no output"]
            first = next((line for line in lines if "error" in line), lines[0])
            raise RuntimeError(f"{os.path.basename(cc)} failed on {name}.c: {first.split(': ', 1)[-1]}")
        os.replace(out, target)
    _remove_stale_builds(target)
    return target


def _remove_stale_builds(kept: pathlib.Path) -> None:
    """Remove the builds of ``kept``'s library (other sources, flags or compilers) built more than
    STALE_DAYS ago. A process that has one loaded keeps its mapped copy; a checkout that needs one
    again builds it again (seconds)."""
    prefix = kept.name.rsplit("-", 1)[0] + "-"
    limit = time.time() - STALE_DAYS * 86400
    for old in kept.parent.glob(prefix + "*.so"):
        try:
            if old != kept and old.stat().st_mtime < limit:
                old.unlink()
        except OSError:  # removed by another process meanwhile, or not ours to remove
            pass


def load(precision: str = "f32") -> ctypes.CDLL | None:
    """The loaded library (once per process and precision), or None with the reason in :data:`last_error`."""
    global last_error
    if precision not in _loaded:
        try:
            lib = ctypes.CDLL(str(build(precision)))
        except (RuntimeError, OSError) as exc:
            last_error = str(exc)
            lib = None
        _loaded[precision] = lib
    return _loaded[precision]

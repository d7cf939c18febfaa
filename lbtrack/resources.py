"""What this machine has (memory, disk), checked against what a run needs: refuse up front, with the numbers.

Shared by the solver (lattice memory, disk room for frames and
checkpoints) and vision (frames read into memory).

The estimates are upper bounds of the arrays a run holds, not measurements;
they exist so that a domain or a file too big for the machine ends in one
clear line instead of a swap storm or an out-of-memory kill.
"""

from __future__ import annotations

import os
import pathlib
import platform
import shutil

# Threads one process may use for its compute (Taichi, torch, ONNX Runtime); unset: all cores.
# A sweep sets it per point so that workers x threads never oversubscribe the cores.
CPU_THREADS_ENV = "LBTRACK_CPU_THREADS"


def cpu_threads() -> int | None:
    """The thread budget of this process from ``LBTRACK_CPU_THREADS`` (None: not limited)."""
    text = os.environ.get(CPU_THREADS_ENV, "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"{CPU_THREADS_ENV}={text!r}: must be an integer >= 1") from None
    if value < 1:
        raise ValueError(f"{CPU_THREADS_ENV}={text!r}: must be an integer >= 1")
    return value


def available_memory() -> int:
    """Bytes of memory available to a new allocation (MemAvailable on Linux; physical memory elsewhere)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 62  # unknown: do not refuse


def check_memory(need: int, what: str) -> None:
    """ValueError naming ``what``, the estimate and what is available, if ``need`` bytes do not fit."""
    have = available_memory()
    if need > have:
        raise ValueError(
            f"{what} needs about {need / 1e9:.1f} GB of memory; this machine has {have / 1e9:.1f} GB available"
        )


def check_disk(folder, need: int, what: str) -> None:
    """ValueError with the numbers if ``folder``'s file system has fewer than ``need`` bytes free."""
    free = shutil.disk_usage(folder).free
    if need > free:
        raise ValueError(f"{what} needs about {need / 1e6:.0f} MB free in {folder}; {free / 1e6:.0f} MB are free")


#: the vector instruction sets speed figures depend on, widest first (flags of /proc/cpuinfo)
ISA_FLAGS = (("avx512_vnni", "VNNI"), ("avx512f", "AVX-512"), ("avx2", "AVX2"))


def machine_name() -> str:
    """CPU model, its vector ISA and core count (and the GPU torch sees, if torch is loaded), for speed tables."""
    import sys

    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
            elif line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
            if flags:  # the first CPU's lines end with its flags
                break
    except OSError:
        pass
    isa = [name for flag, name in ISA_FLAGS if flag in flags]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    name = f"{cores} cores of {model}" + (f" ({' + '.join(reversed(isa))})" if isa else "")
    torch = sys.modules.get("torch")
    if torch is not None and torch.cuda.is_available():
        name += f", GPU {torch.cuda.get_device_name(0)}"
    return name

"""The lattice stepped by the compiled C kernels (``native_step.c``): the CPU twin of :class:`lbm.kernels.Lattice`.

Same fields, same methods, same passes and model; the arrays are numpy
arrays the C code works on in place, each wrapped in a :class:`HostField`
that reads and writes like a Taichi field (``to_numpy``, ``from_numpy``),
so :class:`lbm.solver.ColorGradientSolver` drives either lattice alike.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np

from lbtrack.resources import cpu_threads

from . import node_model
from .kernels import FLUID, INTEGER_STEP_PARAMETERS, OUTLET, SOLID, STEP_PARAMETERS
from .lattice import CX, CY, Q, W

ALIGNMENT = 64  # bytes: one cache line, one AVX-512 vector


def aligned_zeros(shape, dtype) -> np.ndarray:
    """Zeros whose data start on a 64-byte boundary.

    The compiler may peel the first iterations of a vector loop to align its
    accesses; with every array aligned alike, which nodes take the peeled
    (scalar) path is the same in every process, so a run resumed from a
    checkpoint repeats the uninterrupted one bit for bit.
    """
    dtype = np.dtype(dtype)
    n = int(np.prod(shape))
    raw = np.zeros(n * dtype.itemsize + ALIGNMENT, np.uint8)
    start = -raw.ctypes.data % ALIGNMENT
    return raw[start : start + n * dtype.itemsize].view(dtype).reshape(shape)


def plane_stride(nodes: int, itemsize: int) -> int:
    """Entries from one population plane to the next: at least ``nodes``, whole cache lines, and
    PLANE_SHIFT lines on (modulo 64) in the address bits [6, 12) that pick a set of the L1 cache and
    that the CPU compares to match loads with earlier stores.

    The 18 planes of the two colours lie one after the other at this stride, so their
    rows' addresses spread round those 64 lines (39 of 64 is close to the golden ratio, which keeps
    any two planes apart) whatever the lattice's shape. Planes packed end to end could land together:
    at 850 x 250 they did not, at 852 x 250 every plane started within 32 bytes of the same 4 KiB
    offset and the step ran 15 % slower (BENCHMARKS.md).
    """
    line = ALIGNMENT // itemsize
    stride = -(-nodes // line) * line
    shift = (PLANE_SHIFT - stride // line) % 64
    return stride + shift * line


PLANE_SHIFT = 39


def row_pitch(nx: int, itemsize: int) -> tuple[int, int]:
    """(pitch, first): entries from one population row to the next (nx rounded up to whole cache
    lines) and where in its plane row 0 starts (one line less one entry on), so that node x = 1 of
    every row, where the interior's runs of fluid nodes mostly start, starts a line. The C step's
    vector loops then store whole lines (a store across two lines costs two: 1.06x the step at
    848 x 250, BENCHMARKS.md)."""
    line = ALIGNMENT // itemsize
    return -(-nx // line) * line, line - 1


class HostField:
    """A numpy array with the two methods of a Taichi field the solver uses."""

    def __init__(self, shape, dtype, array=None):
        self.array = aligned_zeros(shape, dtype) if array is None else array

    def to_numpy(self) -> np.ndarray:
        return self.array.copy()

    def from_numpy(self, values) -> None:
        np.copyto(self.array, values, casting="same_kind")


_POINTERS = ("fR0", "fR1", "fB0", "fB1", "phi", "rho", "ux", "uy", "force_x", "force_y", "inlet_ux", "inlet_uy")
_POINTERS += ("inlet_phi", "flag", "links", "inlet_links", "inlet_share", "runs", "run_start", "solid", "row_cost")
_POINTERS += ("bulk_nodes", "row_walls")


def _members(real) -> list[tuple[str, type, str]]:
    """(mirror name, ctypes type, C member) of ``native_step.c``'s Lattice struct, in its order.

    The step's parameters are generated into the C struct from the same list
    (:func:`parameter_members`), and every member's offset is checked against
    the compiled struct's (:func:`c_member_offsets`), so the two cannot drift apart.
    """
    i, p = ctypes.c_int, ctypes.c_void_p
    out = [(n, i, n) for n in ("ny", "nx", "threads", "plane", "pitch")]
    out += [(n, p, f"{n[:-1]}[{n[-1]}]" if n[:-1] in ("fR", "fB") else n) for n in _POINTERS]
    out += [(n, i, n) for n in ("n_links", "n_inlet_links")]
    out += [(n, i if n in INTEGER_STEP_PARAMETERS else real, n) for n in _parameter_order()]
    out += [("bulk_update", i, "bulk_update")]
    return out


def _parameter_order() -> list[str]:
    """The step's parameters in the struct's order: the REAL ones, then the integer ones (no padding between)."""
    reals = [n for n in STEP_PARAMETERS if n not in INTEGER_STEP_PARAMETERS]
    return reals + [n for n in STEP_PARAMETERS if n in INTEGER_STEP_PARAMETERS]


def parameter_members() -> str:
    """C declarations of the step's parameters, as ``native_step.c``'s STEP_PARAMETER_MEMBERS expands them."""
    return " ".join(f"{'int' if n in INTEGER_STEP_PARAMETERS else 'REAL'} {n};" for n in _parameter_order())


def c_member_offsets() -> str:
    """C appended to ``native_step.c``: ``lb_member_offset(k)``, offsetof the k-th member of the mirror (-1 past
    the last), for the member-by-member check of :class:`NativeLattice`."""
    offsets = ", ".join(f"offsetof(Lattice, {member})" for _, _, member in _members(ctypes.c_float))
    return (
        f"static const long LB_MEMBER_OFFSETS[] = {{{offsets}}};\n"
        "long lb_member_offset(int k) {\n"
        "    return k >= 0 && k < (int)(sizeof LB_MEMBER_OFFSETS / sizeof *LB_MEMBER_OFFSETS) ? "
        "LB_MEMBER_OFFSETS[k] : -1;\n}\n"
    )


def _structure(real) -> type:
    """ctypes mirror of ``native_step.c``'s Lattice struct (:func:`_members`)."""
    return type("LatticeStruct", (ctypes.Structure,), {"_fields_": [(n, t) for n, t, _ in _members(real)]})


def check_mirror(lib, structure: type) -> None:
    """RuntimeError naming the first member whose offset in the compiled struct is not the mirror's."""
    lib.lb_struct_size.restype = ctypes.c_size_t
    lib.lb_member_offset.restype, lib.lb_member_offset.argtypes = ctypes.c_long, (ctypes.c_int,)
    for k, (name, _) in enumerate(structure._fields_):
        c, mirror = lib.lb_member_offset(k), getattr(structure, name).offset
        if c != mirror:
            raise RuntimeError(f"native_step.c's Lattice has {name} at byte {c}, its mirror at {mirror}")
    if lib.lb_member_offset(len(structure._fields_)) != -1 or lib.lb_struct_size() != ctypes.sizeof(structure):
        raise RuntimeError(
            f"native_step.c's Lattice is {lib.lb_struct_size()} bytes, its mirror {ctypes.sizeof(structure)}"
        )


def fluid_runs(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The runs of consecutive fluid nodes in the interior rows and columns: (n, 2) int32 (x0, x1),
    row by row, and (ny + 1,) int32 starts (row y's runs are rows start[y] .. start[y + 1]).

    The left neighbour of an outlet node is left out of the runs: the C code collides it on its
    own and keeps its velocity, which the outlet takes.
    """
    ny, nx = flags.shape
    runs, start = [], [0]
    for y in range(ny):
        if 0 < y < ny - 1:
            fluid = flags[y, 1 : nx - 1] == FLUID
            if flags[y, nx - 1] == OUTLET:
                fluid[-1] = False
            edges = np.flatnonzero(np.diff(np.concatenate([[0], fluid.astype(np.int8), [0]]))) + 1
            runs.extend(zip(edges[::2], edges[1::2]))
        start.append(len(runs))
    return np.array(runs, np.int32).reshape(-1, 2), np.array(start, np.int32)


class NativeLattice:
    """The fields of one (ny, nx) D2Q9 two-colour lattice, stepped by C (see :class:`lbm.kernels.Lattice`)."""

    def __init__(self, lib, shape, precision, flags, links, repulsion, inlet_links=None, inlet_share=None):
        ny, nx = shape
        self.lib, self.shape, self.repulsion = lib, (ny, nx), bool(repulsion)
        real = np.float32 if precision == "f32" else np.float64
        pitch, first = row_pitch(nx, np.dtype(real).itemsize)
        plane = plane_stride(first + ny * pitch, np.dtype(real).itemsize)
        # fR, fB: one block, see plane_stride and row_pitch. One buffer: the C step works in place
        # (native_step.c: prepull_rows), so buffers 0 and 1 are the same planes, and the solver's
        # alternation is moot.
        planes = aligned_zeros((2, Q, plane), real)
        views = [planes[k, :, first : first + ny * pitch].reshape(Q, ny, pitch)[:, :, :nx] for k in range(2)]
        if not all(np.shares_memory(v, planes) for v in views):
            raise RuntimeError("population planes: numpy copied instead of viewing")
        red, blue = (HostField((Q, ny, nx), real, v) for v in views)
        self.fR, self.fB = [red, red], [blue, blue]
        self.flag = HostField((ny, nx), np.int8)
        self.flag.from_numpy(flags)
        names = ("phi", "rho", "ux", "uy", "force_x", "force_y", "inlet_ux", "inlet_uy", "inlet_phi")
        for name in names:
            setattr(self, name, HostField((ny, nx), real))
        self.n_links = len(links)
        self.n_inlet_links = 0 if inlet_links is None else len(inlet_links)
        self._arrays = {  # held here: the struct points into them
            "links": np.ascontiguousarray(links, np.int32).reshape(-1, 6),
            "inlet_links": np.zeros((0, 8), np.int32)
            if inlet_links is None
            else np.ascontiguousarray(inlet_links, np.int32),
            "inlet_share": np.zeros(0, real) if inlet_share is None else np.ascontiguousarray(inlet_share, real),
        }
        self._arrays["runs"], self._arrays["run_start"] = fluid_runs(flags)
        self._arrays["solid"] = np.ascontiguousarray(flags == SOLID, np.int32)
        self._arrays["row_cost"] = np.zeros(ny, np.float64)  # the step's timings, for its split into blocks
        self._arrays["bulk_nodes"] = np.zeros(ny, np.int32)
        self._arrays["row_walls"] = self._arrays["solid"].sum(axis=1, dtype=np.int32)
        s = _structure(ctypes.c_float if precision == "f32" else ctypes.c_double)()
        s.ny, s.nx, s.threads, s.plane, s.pitch = ny, nx, cpu_threads() or os.cpu_count() or 1, plane, pitch
        fields = {"fR0": self.fR[0], "fR1": self.fR[1], "fB0": self.fB[0], "fB1": self.fB[1], "flag": self.flag}
        fields.update({name: getattr(self, name) for name in names})
        for name in _POINTERS:
            array = fields[name].array if name in fields else self._arrays[name]
            setattr(s, name, array.ctypes.data)
        s.n_links, s.n_inlet_links = self.n_links, self.n_inlet_links
        s.bulk_update = 1
        check_mirror(lib, type(s))  # an edit of one side without the other
        self._struct = s
        self._ref = ctypes.byref(s)
        lib.lb_step.restype = lib.lb_update_moments.restype = ctypes.c_int  # 0, or -1: out of memory
        lib.lb_bounce_back.restype = lib.lb_inlet_bounce_back.restype = None

    @property
    def bulk_update(self) -> bool:
        """Whether the step's bulk vectors (no colour gradient, no force) take the node update without
        the terms that vanish there (default); off, every node takes the full update. The populations
        agree to rounding (tests/test_lbm_native.py); the short update is faster (BENCHMARKS.md)."""
        return bool(self._struct.bulk_update)

    @bulk_update.setter
    def bulk_update(self, on: bool) -> None:
        self._struct.bulk_update = int(bool(on))

    @property
    def bulk_nodes(self) -> int:
        """Nodes the last step updated as bulk (the short update; see ``bulk_update``)."""
        return int(self._arrays["bulk_nodes"].sum())

    def set_parameters(self, **values) -> None:
        """Set every entry of ``STEP_PARAMETERS`` (floats; h_min an int)."""
        if set(values) != set(STEP_PARAMETERS):
            raise KeyError(f"step parameters: expected {sorted(STEP_PARAMETERS)}, got {sorted(values)}")
        if not self.repulsion:
            values = {**values, "A_h": 0.0}  # as the Taichi lattice, which compiles the search out
        for k, v in values.items():
            setattr(self._struct, k, v)

    def step(self, src: int, force_field: bool) -> None:
        """One time step, buffer ``src`` -> buffer ``1 - src`` (the same planes: the step is in place)."""
        if self.lib.lb_step(self._ref, int(src), int(bool(force_field))):
            raise MemoryError("out of memory for the solver's row buffers")

    def update_moments(self, src: int, force_field: bool) -> None:
        """phi, rho and u of the populations in buffer ``src`` (read-out)."""
        if self.lib.lb_update_moments(self._ref, int(src), int(bool(force_field))):
            raise MemoryError("out of memory for the solver's row buffers")

    def apply_bounce_back(self, buf: int) -> None:
        self.lib.lb_bounce_back(self._ref, int(buf))

    def apply_inlet_bounce_back(self, buf: int) -> None:
        self.lib.lb_inlet_bounce_back(self._ref, int(buf))

    def initialise(self, phi0, ux0, uy0, rho0) -> None:
        """Buffer 0: f^R = (1+phi)/2 f^eq(rho, u), f^B = (1-phi)/2 f^eq(rho, u).

        Computed in the lattice's precision as ``Lattice.initialise`` does, not with the float64
        ``lattice.equilibrium``, so that both kernels start from the same populations.
        """
        real = self.phi.array.dtype.type
        ux, uy, r = (np.asarray(a, real) for a in (ux0, uy0, rho0))
        usq = node_model.kinetic(ux, uy)
        cR = real(0.5) * (real(1) + np.asarray(phi0, real))
        for i in range(Q):
            feq = node_model.equilibrium(real(W[i]), r, real(CX[i]) * ux + real(CY[i]) * uy, usq)
            self.fR[0].array[i] = cR * feq
            self.fB[0].array[i] = feq - cR * feq

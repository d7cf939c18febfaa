"""ColorGradientSolver: the public face of the two-phase D2Q9 solver.

Build it on a domain (ny, nx) with a solid mask and :class:`FluidParameters`,
set a phase field (and velocity), step it, and read phi, rho, u back as
numpy arrays in image order (rows = y, columns = x, lattice units).
"""

from __future__ import annotations

import os

import numpy as np

from lbtrack.resources import check_memory

from . import backend, native_build
from .errors import InstabilityError, ParameterError
from .kernels import FLUID, INLET, OUTLET, SOLID, Lattice
from .lattice import CX, CY, OPPOSITE, Q, W
from .native_lattice import NativeLattice
from .node_model import step_parameter_values
from .parameters import FluidParameters, validate_inlet_velocity

#: bytes per node the solver holds: 2 buffers x 2 colours x 9 populations (the Taichi kernels; the
#: native one steps one buffer in place) + 9 moment, force and
#: inlet fields (float32), flags, the native kernel's int32 wall mask, and the labelling's
#: temporaries (phi, labels, distances)
SOLVER_BYTES_PER_NODE = 2 * 2 * 9 * 4 + 9 * 4 + 1 + 4 + 64
KERNELS = ("auto", "native", "taichi")
#: environment variable that chooses the kernel where the code asks for "auto"
KERNEL_ENV = "LBTRACK_KERNEL"


def wall_links(solid: np.ndarray) -> np.ndarray:
    """Bounce-back links (ys, xs, j, yf, xf, opp(j)): solid node s next to fluid node f = s + c_j.

    The fluid node pulls direction j from s; half-way bounce-back makes that
    the population f*_opp(j) it sent into the wall. Periodic wrap at the edges.
    """
    ny, nx = solid.shape
    rows = []
    ys, xs = np.nonzero(solid)
    for j in range(1, Q):
        yf = (ys + CY[j]) % ny
        xf = (xs + CX[j]) % nx
        keep = ~solid[yf, xf]
        n = int(keep.sum())
        rows.append(np.stack([ys[keep], xs[keep], np.full(n, j), yf[keep], xf[keep], np.full(n, OPPOSITE[j])], axis=1))
    return np.concatenate(rows).astype(np.int32) if rows else np.zeros((0, 6), np.int32)


def inlet_links(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Links (ys, xs, j, yf, xf, opp(j), cx_j, cy_j) from each inlet node s into fluid f = s + c_j
    (c_jx = +1), and each link's share k_j = 6 w_j / sum of 6 w over its node's links.

    The shares of one inlet node sum to 1 in x-momentum, so the node
    delivers its whole rho0 u_in even where a wall takes one of its diagonals.
    """
    ny, nx = flags.shape
    ys, xs = np.nonzero(flags == INLET)
    rows, weight = [], []
    for j in range(1, Q):
        if CX[j] != 1:
            continue
        yf = (ys + CY[j]) % ny
        xf = xs + 1
        keep = flags[yf, xf] == FLUID
        n = int(keep.sum())
        cols = (ys[keep], xs[keep], np.full(n, j), yf[keep], xf[keep], np.full(n, OPPOSITE[j]))
        rows.append(np.stack([*cols, np.full(n, CX[j]), np.full(n, CY[j])], axis=1))
        weight.append(np.full(n, W[j]))
    links = np.concatenate(rows).astype(np.int32)
    w = np.concatenate(weight)
    node_total = np.zeros(flags.shape)
    np.add.at(node_total, (links[:, 0], links[:, 1]), w)
    return links, w / node_total[links[:, 0], links[:, 1]]


class ColorGradientSolver:
    """Colour-gradient lattice Boltzmann solver for two immiscible fluids.

    Parameters
    ----------
    shape : (ny, nx)
        Lattice size in nodes (one node = one pixel of the frames).
    params : FluidParameters
        Physical parameters (lattice units).
    solid : bool array (ny, nx), optional
        Wall nodes (half-way bounce-back). Default: none (fully periodic).
    inlet : dict, optional
        Velocity inlet in the first column: ``{"mask": bool (ny, nx), "ux":
        ..., "uy": ..., "phi": ...}`` with arrays (or scalars) giving the
        velocity (lu/ts) and phase imposed at the masked nodes: bounce-back
        with the imposed momentum, so each inlet node delivers exactly
        rho0 u_x of mass per step (rho0 = 1), (1 + phi)/2 of it dispersed.
    outlet : bool array (ny, nx), optional
        Pressure-outlet nodes (density ``params.outlet_rho``, velocity and
        colour of the node to their left), in the last column.
    arch : str
        Taichi arch ("cpu", "cuda", "vulkan", "metal", "auto").
    kernel : {"auto", "native", "taichi"}
        What steps the lattice on a CPU: "native" the C kernels of
        ``lbm/native_step.c`` (vectorised; compiled at first use with the
        machine's C compiler), "taichi" the Taichi kernels of
        ``lbm/kernels.py`` (the ones that run on GPUs). "auto" (default):
        native where the arch is the CPU and a C compiler works, else Taichi.
        ``LBTRACK_KERNEL`` overrides "auto".

    Attributes
    ----------
    step_count : int
        Time steps done since the initial condition (ts).
    arch : str
        The arch that actually runs.
    kernel : str
        "native" or "taichi": what actually steps the lattice.
    """

    def __init__(
        self,
        shape,
        params: FluidParameters,
        solid=None,
        inlet=None,
        outlet=None,
        arch: str = "cpu",
        precision: str = "f32",
        kernel: str = "auto",
    ):
        ny, nx = (int(s) for s in shape)
        if ny < 3 or nx < 3:
            raise ParameterError(f"domain {shape} too small: need at least 3x3 nodes")
        if not isinstance(params, FluidParameters):
            raise TypeError("params must be a FluidParameters")
        check_memory(ny * nx * SOLVER_BYTES_PER_NODE, f"a {nx} x {ny} lattice")
        self.shape = (ny, nx)
        self.params = params
        self.arch = backend.init(arch, precision)
        self.precision = precision
        self.step_count = 0
        real = backend.real_type()
        self._np_real = np.float32 if precision == "f32" else np.float64

        flags = np.zeros((ny, nx), np.int8)
        self.solid = np.zeros((ny, nx), bool) if solid is None else self._mask(solid, "solid")
        flags[self.solid] = SOLID
        in_ux = np.zeros((ny, nx))
        in_uy = np.zeros((ny, nx))
        in_phi = np.zeros((ny, nx))
        if inlet is not None:
            m = self._mask(inlet["mask"], "inlet mask")
            ux = np.broadcast_to(np.asarray(inlet.get("ux", 0.0), float), (ny, nx))
            uy = np.broadcast_to(np.asarray(inlet.get("uy", 0.0), float), (ny, nx))
            ph = np.broadcast_to(np.asarray(inlet.get("phi", -1.0), float), (ny, nx))
            validate_inlet_velocity(ux[m], uy[m])
            if np.any(np.abs(ph[m]) > 1):
                raise ParameterError("inlet phi must lie in [-1, 1]")
            if np.any(m[:, 1:]):
                raise ParameterError("inlet nodes must lie in the first column (the inflow is from the left)")
            flags[m & ~self.solid] = INLET
            in_ux[m], in_uy[m], in_phi[m] = ux[m], uy[m], ph[m]
        if outlet is not None:
            m = self._mask(outlet, "outlet mask")
            if np.any(m[:, :-1]):
                raise ParameterError("outlet nodes must lie in the last column (the outflow is to the right)")
            flags[m & ~self.solid & (flags != INLET)] = OUTLET
        self.flags = flags

        links, shares = inlet_links(flags) if np.any(flags == INLET) else (None, None)
        lib = self._native_library(kernel, precision)
        lattice_args = (flags, wall_links(self.solid), params.A_h > 0.0)
        if lib is not None:
            self._lat = NativeLattice(lib, (ny, nx), precision, *lattice_args, inlet_links=links, inlet_share=shares)
        else:
            self._lat = Lattice((ny, nx), real, *lattice_args, inlet_links=links, inlet_share=shares)
        self.kernel = "taichi" if lib is None else "native"
        self._lat.set_parameters(**step_parameter_values(params))
        self._cur = 0
        self._has_force_field = False
        self._lat.inlet_ux.from_numpy(in_ux.astype(self._np_real))
        self._lat.inlet_uy.from_numpy(in_uy.astype(self._np_real))
        self._lat.inlet_phi.from_numpy(in_phi.astype(self._np_real))
        self.set_state(np.full((ny, nx), -1.0))

    def _native_library(self, kernel: str, precision: str):
        """The compiled C kernels if ``kernel`` asks for them and they run here, else None (Taichi)."""
        source = "kernel"
        if kernel == "auto" and os.environ.get(KERNEL_ENV):
            kernel, source = os.environ[KERNEL_ENV], KERNEL_ENV
        if kernel not in KERNELS:
            raise ParameterError(f"{source} {kernel!r}: choose one of {', '.join(KERNELS)}")
        if kernel == "taichi" or (kernel == "auto" and self.arch != "cpu"):
            return None
        if self.arch != "cpu":
            raise ParameterError(f"kernel 'native' runs on the CPU only, not on {self.arch}")
        lib = native_build.load(precision)
        if lib is None and kernel == "native":
            raise ParameterError(f"the native kernels cannot be built here: {native_build.last_error}")
        return lib

    def _mask(self, m, name):
        m = np.asarray(m)
        if m.shape != self.shape:
            raise ParameterError(f"{name} has shape {m.shape}, expected {self.shape}")
        return m.astype(bool)

    # ------------------------------------------------------------------ state
    def set_state(self, phi, ux=0.0, uy=0.0, rho=1.0) -> None:
        """Set the initial condition: f^k = (1 +- phi)/2 f^eq(rho, u).

        phi in [-1, 1] (+1 dispersed), u in lu/ts, rho in mass/node; arrays of
        shape (ny, nx) or scalars. Resets ``step_count`` to 0.
        """
        shp = self.shape
        arrays = [
            np.ascontiguousarray(np.broadcast_to(np.asarray(v, float), shp), dtype=self._np_real)
            for v in (phi, ux, uy, rho)
        ]
        if np.any(np.abs(arrays[0]) > 1):
            raise ParameterError("phi must lie in [-1, 1]")
        validate_inlet_velocity(arrays[1], arrays[2])
        self._lat.initialise(*arrays)
        self._cur = 0
        if self._lat.n_links:
            self._lat.apply_bounce_back(0)
        if self._lat.n_inlet_links:
            self._lat.apply_inlet_bounce_back(0)
        self._lat.ux.from_numpy(arrays[1])
        self._lat.uy.from_numpy(arrays[2])
        self.step_count = 0
        self._moments()

    def set_force_field(self, fx, fy) -> None:
        """Add a per-node body force density (fx, fy), shape (ny, nx), lattice units.

        It acts on top of ``params.body_force`` (Guo scheme), for example to
        push chosen droplets. Pass None to remove it.
        """
        if fx is None:
            self._has_force_field = False
            return
        arrays = [
            np.ascontiguousarray(np.broadcast_to(np.asarray(v, float), self.shape), dtype=self._np_real)
            for v in (fx, fy)
        ]
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ParameterError("force field contains NaN or inf")
        self._lat.force_x.from_numpy(arrays[0])
        self._lat.force_y.from_numpy(arrays[1])
        self._has_force_field = True

    def update_inlet(self, phi=None, ux=None, uy=None) -> None:
        """Change what the inlet imposes (arrays (ny, nx) or scalars; only inlet nodes matter).

        Used for time-dependent inlets such as a pulsed dispersed-phase supply.
        """
        inlet = self.flags == INLET
        lat = self._lat
        for value, field, name in ((phi, lat.inlet_phi, "phi"), (ux, lat.inlet_ux, "ux"), (uy, lat.inlet_uy, "uy")):
            if value is None:
                continue
            arr = field.to_numpy()
            new = np.broadcast_to(np.asarray(value, float), self.shape)
            if name == "phi" and np.any(np.abs(new[inlet]) > 1):
                raise ParameterError("inlet phi must lie in [-1, 1]")
            arr[inlet] = new[inlet]
            field.from_numpy(arr.astype(self._np_real))
        a, b, _ = self._inlet_arrays()
        validate_inlet_velocity(a[inlet], b[inlet])

    def _moments(self):
        self._lat.update_moments(self._cur, self._has_force_field)

    def step(self, n: int = 1) -> None:
        """Advance n time steps. Raises InstabilityError on NaN or |u| too large."""
        check_every = self.params.check_every
        read = True  # phi, rho, u are of the current populations (nothing stepped yet)
        for _ in range(int(n)):
            self._lat.step(self._cur, self._has_force_field)
            self._cur = 1 - self._cur
            self.step_count += 1
            read = self.step_count % check_every == 0
            if read:
                self._moments()  # u of the current populations (the native step keeps no u)
                self.check_stability()
        if not read:
            self._moments()

    def check_stability(self) -> float:
        """Return max |u| (lu/ts); raise InstabilityError if NaN or above the limit."""
        ux, uy = self.velocity
        speed = np.hypot(ux, uy)
        nan = not np.all(np.isfinite(speed))
        umax = float(np.nanmax(speed)) if speed.size else 0.0
        if nan or umax > self.params.max_velocity:
            what = "NaN in the velocity field" if nan else f"|u| = {umax:.3g} > {self.params.max_velocity}"
            raise InstabilityError(
                f"unstable at step {self.step_count}: {what}. Likely causes: tau too close to 0.5, "
                f"surface tension A or repulsion A_h too strong, or an inlet velocity too high."
            )
        return umax

    # --------------------------------------------------------------- read-out
    @property
    def phi(self) -> np.ndarray:
        """Phase field (ny, nx), +1 dispersed, -1 continuous; walls read wall_phi."""
        return self._lat.phi.to_numpy()

    @property
    def rho(self) -> np.ndarray:
        """Total density (ny, nx), mass per node."""
        return self._lat.rho.to_numpy()

    @property
    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(ux, uy), each (ny, nx), lu/ts, at the same time as :attr:`phi` and :attr:`rho`
        (u = (sum_i c_i f_i + F/2)/rho of the current populations); y points down the rows. Zero in walls."""
        ux, uy = self._lat.ux.to_numpy(), self._lat.uy.to_numpy()
        ux[self.solid] = 0.0
        uy[self.solid] = 0.0
        return ux, uy

    def colour_masses(self) -> tuple[float, float]:
        """Total mass of the dispersed (R) and continuous (B) fluid in the fluid nodes, summed in float64.

        Inlet and outlet nodes are boundary conditions and hold none: what an
        inlet node stores is on its way in.
        """
        fR = self._lat.fR[self._cur].to_numpy().astype(np.float64)
        fB = self._lat.fB[self._cur].to_numpy().astype(np.float64)
        fluid = self.flags == FLUID
        return float(fR[:, fluid].sum()), float(fB[:, fluid].sum())

    def populations(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the stored (post-collision) populations f^R, f^B, shape (9, ny, nx)."""
        return self._lat.fR[self._cur].to_numpy(), self._lat.fB[self._cur].to_numpy()

    def _load_populations(self, fR, fB, ux, uy, step):
        self._cur = 0
        lat = self._lat
        lat.fR[0].from_numpy(np.ascontiguousarray(fR, dtype=self._np_real))
        lat.fB[0].from_numpy(np.ascontiguousarray(fB, dtype=self._np_real))
        if lat.n_links:
            lat.apply_bounce_back(0)
        lat.ux.from_numpy(np.ascontiguousarray(ux, dtype=self._np_real))
        lat.uy.from_numpy(np.ascontiguousarray(uy, dtype=self._np_real))
        self.step_count = int(step)
        self._moments()

    def _inlet_arrays(self):
        lat = self._lat
        return lat.inlet_ux.to_numpy(), lat.inlet_uy.to_numpy(), lat.inlet_phi.to_numpy()

"""Save and restore the full solver state to HDF5.

A checkpoint holds the post-collision populations of both colours, the
velocity field (so that read-outs right after a restore are complete),
the node flags, inlet arrays, the step count and every parameter. A run
restored from it continues bit-for-bit like the uninterrupted run on the
same arch and precision.
"""

from __future__ import annotations

import h5py

from .kernels import INLET, OUTLET, SOLID
from .parameters import FluidParameters
from .solver import ColorGradientSolver

FORMAT_VERSION = 1
#: uncompressed bytes per node of a checkpoint (populations, velocity, flags, inlet values)
CHECKPOINT_BYTES_PER_NODE = 2 * 9 * 4 + 5 * 4 + 1


def save_checkpoint(solver: ColorGradientSolver, target, group: str = "checkpoint") -> None:
    """Write the state into ``target[group]`` (target: path or open h5py.File), replacing it."""
    own = not isinstance(target, (h5py.File, h5py.Group))
    h5 = h5py.File(target, "a") if own else target
    try:
        if group in h5:
            del h5[group]
        g = h5.create_group(group)
        fR, fB = solver.populations()
        ux, uy = solver._lat.ux.to_numpy(), solver._lat.uy.to_numpy()
        in_ux, in_uy, in_phi = solver._inlet_arrays()
        for name, arr in (
            ("fR", fR),
            ("fB", fB),
            ("ux", ux),
            ("uy", uy),
            ("flags", solver.flags),
            ("inlet_ux", in_ux),
            ("inlet_uy", in_uy),
            ("inlet_phi", in_phi),
        ):
            g.create_dataset(name, data=arr, compression="gzip", compression_opts=1)
        g.attrs.update(
            step=solver.step_count,
            params=solver.params.to_json(),
            arch=solver.arch,
            precision=solver.precision,
            format_version=FORMAT_VERSION,
        )
        h5.flush()
    finally:
        if own:
            h5.close()


def load_checkpoint(source, group: str = "checkpoint", arch: str = "cpu") -> ColorGradientSolver:
    """Rebuild a solver from a checkpoint written by :func:`save_checkpoint`."""
    own = not isinstance(source, (h5py.File, h5py.Group))
    try:
        h5 = h5py.File(source, "r") if own else source
    except OSError as exc:
        raise ValueError(f"{source}: not a readable HDF5 file ({exc})") from None
    try:
        if group not in h5:
            raise ValueError(f"{source}: no /{group} group (not a checkpoint)")
        g = h5[group]
        flags = g["flags"][()]
        params = FluidParameters.from_json(g.attrs["params"])
        inlet_mask = flags == INLET
        inlet = None
        if inlet_mask.any():
            inlet = {"mask": inlet_mask, "ux": g["inlet_ux"][()], "uy": g["inlet_uy"][()], "phi": g["inlet_phi"][()]}
        solver = ColorGradientSolver(
            flags.shape,
            params,
            solid=flags == SOLID,
            inlet=inlet,
            outlet=flags == OUTLET,
            arch=arch,
            precision=str(g.attrs.get("precision", "f32")),
        )
        solver._load_populations(g["fR"][()], g["fB"][()], g["ux"][()], g["uy"][()], int(g.attrs["step"]))
        return solver
    finally:
        if own:
            h5.close()

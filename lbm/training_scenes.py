"""Random flows for the detector's training data: scenes that are not the two validation channels.

A :class:`TrainingScene` is a scenario (``lbm.simulate`` runs it like the
channels) drawn from a seed by :meth:`TrainingScene.draw`: a channel whose
top and bottom walls follow random piecewise-linear profiles (constrictions,
expansions, asymmetric steps), with up to three round obstacles, fed with
plug flow at the left and open at the right; its upstream part starts
filled with an emulsion of random packing (area fraction 0.1-0.8 of the
fluid there), droplet diameter (14-46 lu, polydisperse), viscosity ratio
(0.25-4), surface tension, interface width and repulsion strength (weak enough
in some scenes that pressed droplets merge; squeezed ones break up in the
constrictions). The solver labels every frame with its exact
droplets, so the labels of the training data are the ground truth's rule.

The rule the detector's model card states: no frame, geometry or seed of the
validation channels. These scenes are their own scenario (``name`` =
``"scene"``), none has the validation channels' shapes (850 x 250, 950 x 500;
:meth:`TrainingScene.params` refuses them), none has their walls (no thin
nozzle, no single linear taper from a packed wide section), and their seeds
count from :data:`FIRST_SEED`, above any seed a channel run uses.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import ndimage

from .parameters import FluidParameters
from .phase_field import tanh_disks
from .scenarios import _Scenario

FIRST_SEED = 10_000
VALIDATION_SHAPES = ((250, 850), (500, 950))  # (ny, nx) of the simple and tapered channels
KINDS = ("constriction", "expansion", "obstacles", "step")


@dataclasses.dataclass
class TrainingScene(_Scenario):
    """One random training flow (lengths in lu, speeds in lu/ts, times in ts).

    ``top`` and ``bottom``: (x, y) control points of the wall profiles (y of
    the wall's fluid-side edge, measured from the top); ``obstacles``: (cx,
    cy, r) disks; ``droplets``: (cx, cy, r) of the initial emulsion. The
    inlet feeds the continuous phase only.
    """

    nx: int = 384
    ny: int = 256
    u_inlet: float = 0.01
    kind: str = "constriction"
    top: tuple = ()
    bottom: tuple = ()
    obstacles: tuple = ()
    droplets: tuple = ()
    steps_per_frame: int = 150
    frames: int = 24

    name = "scene"

    def params(self) -> FluidParameters:
        if (self.ny, self.nx) in VALIDATION_SHAPES:
            raise ValueError(f"a training scene of {self.nx} x {self.ny} has a validation channel's shape")
        return super().params()

    def _wall(self, points) -> np.ndarray:
        px, py = np.asarray(points, float).T
        return np.interp(np.arange(self.nx, dtype=float), px, py)

    def solid(self) -> np.ndarray:
        y = np.arange(self.ny, dtype=float)[:, None]
        s = (y < self._wall(self.top)[None, :]) | (y > self._wall(self.bottom)[None, :])
        if self.obstacles:
            yy, xx = np.mgrid[0 : self.ny, 0 : self.nx].astype(float)
            for cx, cy, r in self.obstacles:
                s |= np.hypot(xx - cx, yy - cy) <= r
        s[0] = s[-1] = True
        return s

    def initial_phase(self) -> np.ndarray:
        if not self.droplets:
            return -np.ones(self.shape)
        d = np.asarray(self.droplets, float)
        phi = tanh_disks(self.shape, d[:, :2], d[:, 2])
        phi[self.solid()] = -1.0
        return phi

    @classmethod
    def draw(cls, seed: int, frames: int = 16) -> TrainingScene:
        """The scene of ``seed`` (>= FIRST_SEED): geometry, emulsion and fluids, all from one generator."""
        if seed < FIRST_SEED:
            raise ValueError(f"training scene seeds start at {FIRST_SEED} (below are the channels' seeds)")
        rng = np.random.default_rng([seed, 7])
        nx = int(rng.integers(12, 17)) * 32
        ny = int(rng.integers(6, 11)) * 32
        kind = KINDS[int(rng.integers(len(KINDS)))]
        top, bottom, obstacles = _geometry(kind, nx, ny, rng)
        narrowest = min(b - t for (_, t), (_, b) in zip(top, bottom))
        diameter = rng.uniform(14, 46)
        diameter = min(diameter, 0.8 * narrowest)
        scene = cls(
            nx=nx,
            ny=ny,
            kind=kind,
            top=top,
            bottom=bottom,
            obstacles=obstacles,
            seed=seed,
            frames=frames,
            steps_per_frame=int(rng.integers(6, 11)) * 50,
        )
        # the speed in the narrowest section stays below 0.05 lu/ts (low Mach number)
        widest = max(b - t for (_, t), (_, b) in zip(top, bottom))
        scene.u_inlet = float(rng.uniform(0.003, 0.015) * min(1.0, 3.5 * narrowest / widest))
        nu_c = rng.uniform(0.05, 0.25)
        ratio = float(np.exp(rng.uniform(np.log(0.25), np.log(4.0))))
        nu_d = float(np.clip(ratio * nu_c, 0.02, 0.5))
        scene.tau_continuous, scene.tau_dispersed = 0.5 + 3 * nu_c, 0.5 + 3 * nu_d
        scene.A = float(rng.uniform(0.02, 0.1))
        scene.beta = float(rng.uniform(0.6, 0.95))
        scene.A_h = float(rng.uniform(0.01, 0.15))  # the weaker ones let pressed droplets merge
        scene.h_min = float(rng.uniform(3.0, 5.0))
        packing = rng.uniform(0.1, 0.8)
        solid = scene.solid()
        scene.droplets = _emulsion(solid, int(rng.uniform(0.35, 0.7) * nx), diameter, packing, rng)
        return scene


def _geometry(kind, nx, ny, rng):
    """(top, bottom, obstacles) of a scene: control points of both walls and (cx, cy, r) disks."""
    xs = np.sort(rng.uniform(0.15, 0.85, 3)) * nx
    xs = [0.0, *xs.tolist(), nx - 1.0]
    margin = 4.0
    full = ny - 1 - 2 * margin
    if kind == "constriction":
        squeeze = rng.uniform(0.25, 0.7)
        h = [1.0, 1.0, squeeze, squeeze if rng.random() < 0.5 else rng.uniform(squeeze, 1.0), rng.uniform(squeeze, 1.0)]
    elif kind == "expansion":
        narrow = rng.uniform(0.35, 0.7)
        h = [narrow, narrow, rng.uniform(narrow, 1.0), 1.0, 1.0]
    elif kind == "step":
        low = rng.uniform(0.45, 0.8)
        h = [1.0, 1.0, low, low, low] if rng.random() < 0.5 else [low, low, 1.0, 1.0, 1.0]
    else:
        h = [1.0] * 5
    offset = rng.uniform(-0.5, 0.5, 5) if kind != "step" else np.full(5, rng.choice([-1.0, 1.0]))
    top, bottom = [], []
    for x, hk, ok in zip(xs, h, offset):
        half = hk * full / 2
        centre = ny / 2 + ok * (full / 2 - half)  # an off-centre section stays inside the box
        top.append((round(x, 2), round(centre - half, 2)))
        bottom.append((round(x, 2), round(centre + half, 2)))
    obstacles = []
    n_obstacles = int(rng.integers(1, 4)) if kind == "obstacles" else int(rng.random() < 0.2)
    for _ in range(n_obstacles):
        r = rng.uniform(0.06, 0.16) * ny
        obstacles.append((round(rng.uniform(0.3, 0.8) * nx, 2), round(rng.uniform(0.3, 0.7) * ny, 2), round(r, 2)))
    return tuple(top), tuple(bottom), tuple(obstacles)


def _emulsion(solid, length, diameter, packing, rng):
    """(cx, cy, r) of droplets filling the fluid left of ``length`` to about ``packing`` of its area.

    Dense packings (>= 0.5) start on a jittered hexagonal lattice of the
    pitch that gives that fraction; sparser ones by random sequential
    placement of polydisperse droplets (diameters +-25 %), films >= 3 lu.
    """
    ny, nx = solid.shape
    clearance = ndimage.distance_transform_edt(~solid)
    region = ~solid
    region[:, length:] = False
    area = region.sum()
    placed = []
    if packing >= 0.5:
        pitch = diameter * math.sqrt(math.pi / (2 * math.sqrt(3) * packing))
        r = diameter / 2
        for j, cy in enumerate(np.arange(r + 1, ny - r, pitch * math.sqrt(3) / 2)):
            for cx in np.arange(r + 2 + (pitch / 2) * (j % 2), length - r, pitch):
                x, y = cx + rng.uniform(-0.8, 0.8), cy + rng.uniform(-0.8, 0.8)
                if clearance[int(round(y)), int(round(x))] > r + 2:
                    placed.append((round(x, 2), round(y, 2), round(r, 2)))
        return tuple(placed)
    filled = 0.0
    for _ in range(4000):
        if filled >= packing * area:
            break
        r = diameter / 2 * rng.uniform(0.75, 1.25)
        x, y = rng.uniform(r + 2, max(r + 3, length - r)), rng.uniform(r, ny - r)
        if clearance[int(y), int(x)] <= r + 2:
            continue
        if any(math.hypot(x - px, y - py) < r + pr + 3 for px, py, pr in placed):
            continue
        placed.append((round(x, 2), round(y, 2), round(r, 2)))
        filled += math.pi * r * r
    return tuple(placed)

"""The two flows of the paper as small, editable configurations.

Each scenario is a dataclass: its fields are the knobs a user turns
(geometry in lattice units lu, velocities in lu/ts, times in time steps ts);
its methods turn them into the solver's inputs (solid mask, inlet, outlet,
parameters, initial phase field, the inlet's phase at a given step).
Copy one, change fields, and hand it to :func:`lbm.simulate.simulate`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .parameters import FluidParameters
from .phase_field import tanh_disks


@dataclasses.dataclass
class _Scenario:
    nx: int
    ny: int
    u_inlet: float
    tau_dispersed: float = 1.0
    tau_continuous: float = 1.0
    A: float = 0.04
    beta: float = 0.7
    A_h: float = 0.02
    h_min: float = 3.0
    steps_per_frame: int = 200
    frames: int = 150
    seed: int = 0

    name = "scenario"

    #: the smallest value of each field (geometry in lu, times in ts); a field not named here must be >= 0
    minima = {"nx": 1, "ny": 1, "steps_per_frame": 1, "frames": 2}

    def params(self) -> FluidParameters:
        """The fluid parameters; refuses (ValueError, one line) a scenario that cannot run.

        Every field is checked first: an ``int`` field must be an integer, a ``float`` field a finite
        number, each at least its ``minima`` (0 where none is named); then the geometry must fit the box
        (``check_geometry``); the fluid's own ranges are FluidParameters'.
        """
        for field in dataclasses.fields(self):
            if field.type not in ("int", "float", int, float):
                continue  # a name or a flag: the scenario's own methods say what they accept
            value, low = getattr(self, field.name), self.minima.get(field.name, 0)
            integer = field.type in ("int", int)
            if isinstance(value, bool) or not isinstance(
                value, (int, np.integer) if integer else (int, float, np.number)
            ):
                raise ValueError(f"{field.name} = {value!r}: must be {'an integer' if integer else 'a number'}")
            if not np.isfinite(value):
                raise ValueError(f"{field.name} = {value!r}: must be a finite number")
            if field.name in ("tau_dispersed", "tau_continuous", "A", "beta", "A_h", "h_min"):
                continue  # FluidParameters says what their ranges are
            if value < low:
                what = "a finite speed" if field.name == "u_inlet" else "an integer" if integer else "a number"
                raise ValueError(
                    f"{field.name} = {value!r}: must be {what} >= {low}" + " lu/ts" * (field.name == "u_inlet")
                )
        self.check_geometry()
        return FluidParameters(
            tau_dispersed=self.tau_dispersed,
            tau_continuous=self.tau_continuous,
            A=self.A,
            beta=self.beta,
            A_h=self.A_h,
            h_min=self.h_min,
        )

    def check_geometry(self) -> None:
        """ValueError when the scenario's walls and nozzle do not fit its nx x ny box."""

    @property
    def shape(self):
        return (self.ny, self.nx)

    def boundaries(self):
        """(inlet mask, outlet mask): the first and last fluid columns."""
        solid = self.solid()
        inlet = np.zeros(self.shape, bool)
        outlet = np.zeros(self.shape, bool)
        inlet[:, 0] = ~solid[:, 0]
        outlet[:, -1] = ~solid[:, -1]
        return inlet, outlet

    def inlet_velocity(self):
        """(ux, uy) imposed at the inlet: plug flow u_inlet (lu/ts)."""
        return np.full(self.shape, self.u_inlet), np.zeros(self.shape)

    def inlet_phi(self, step: int) -> np.ndarray:
        """Phase imposed at the inlet at time step ``step`` (continuous phase by default)."""
        return -np.ones(self.shape)

    def inlet_switch_period(self) -> int:
        """Steps between possible changes of :meth:`inlet_phi` (the run advances in such chunks)."""
        return self.steps_per_frame

    def description(self) -> dict:
        d = dataclasses.asdict(self)
        d["name"] = self.name
        return d


@dataclasses.dataclass
class SimpleChannel(_Scenario):
    """Droplets produced one by one from a thin nozzle, flowing down a straight channel.

    The left boundary feeds plug flow at ``u_inlet``. A thin nozzle (two
    thin walls, inner width ``nozzle_width``, length ``nozzle_length``)
    sits on the channel axis; through it the dispersed phase is injected in
    pulses (``pulse_on`` of every ``pulse_period`` steps), the continuous phase
    flows around it. Each pulse makes one plug that rounds up into a droplet
    past the nozzle: a pulsed co-flow generator. (A steady planar thread does
    not pinch off in 2D: there is no Rayleigh-Plateau instability.)

    ``pulse_jitter`` (ts) makes the pulses unequal, as a real pump's are: each
    pulse's on-time is ``pulse_on`` plus a uniform draw in
    [-pulse_jitter, pulse_jitter] seeded by ``seed`` and the pulse number,
    rounded to the inlet's switching period. 0 (the default): equal pulses,
    and ``seed`` changes nothing in this channel.
    """

    nx: int = 850
    ny: int = 250
    u_inlet: float = 0.03
    nozzle_width: int = 40
    nozzle_length: int = 20
    wall_thickness: int = 2
    pulse_on: int = 1250
    pulse_period: int = 2500
    pulse_jitter: int = 0
    steps_per_frame: int = 250
    frames: int = 160

    name = "simple"
    minima = _Scenario.minima | {"nozzle_width": 1, "wall_thickness": 1, "pulse_on": 1, "pulse_period": 1}

    def check_geometry(self) -> None:
        if self.nozzle_width + 2 * self.wall_thickness >= self.ny - 2:
            raise ValueError(
                f"nozzle_width + 2 wall_thickness = {self.nozzle_width + 2 * self.wall_thickness} lu: "
                f"must be less than ny - 2 = {self.ny - 2} (the nozzle must fit the channel)"
            )
        if self.nozzle_length >= self.nx - 2:
            raise ValueError(f"nozzle_length = {self.nozzle_length}: must be less than nx - 2 = {self.nx - 2}")
        if self.pulse_on > self.pulse_period:
            raise ValueError(f"pulse_on = {self.pulse_on}: must be at most pulse_period = {self.pulse_period}")

    def solid(self) -> np.ndarray:
        s = np.zeros(self.shape, bool)
        s[0] = s[-1] = True
        yc = self.ny // 2
        half = self.nozzle_width // 2
        t = self.wall_thickness
        s[yc - half - t : yc - half, : self.nozzle_length] = True
        s[yc + half : yc + half + t, : self.nozzle_length] = True
        return s

    def _nozzle_rows(self):
        yc = self.ny // 2
        half = self.nozzle_width // 2
        return slice(yc - half, yc + half)

    def params(self) -> FluidParameters:
        for name in ("pulse_on", "pulse_period"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} = {value!r}: must be an integer >= 1 ts")
        if not isinstance(self.pulse_jitter, (int, np.integer)) or self.pulse_jitter < 0:
            raise ValueError(f"pulse_jitter = {self.pulse_jitter!r}: must be an integer >= 0 ts")
        return super().params()

    def pulse_on_time(self, pulse: int) -> int:
        """Steps (ts) that pulse number ``pulse`` injects the dispersed phase for."""
        if not self.pulse_jitter:
            return self.pulse_on
        g = self.inlet_switch_period()
        draw = np.random.default_rng([self.seed, pulse]).uniform(-self.pulse_jitter, self.pulse_jitter)
        return int(np.clip(self.pulse_on + g * round(draw / g), g, max(g, self.pulse_period - g)))

    def inlet_phi(self, step: int) -> np.ndarray:
        phi = -np.ones(self.shape)
        if step % self.pulse_period < self.pulse_on_time(step // self.pulse_period):
            phi[self._nozzle_rows(), 0] = 1.0
        return phi

    def inlet_switch_period(self) -> int:
        return math.gcd(self.steps_per_frame, math.gcd(self.pulse_on, self.pulse_period))

    def initial_phase(self) -> np.ndarray:
        return -np.ones(self.shape)

    @classmethod
    def quick(cls, **kw):
        """A small, fast variant for tests and demos."""
        base = dict(
            nx=320,
            ny=96,
            nozzle_width=16,
            nozzle_length=30,
            u_inlet=0.04,
            pulse_on=400,
            pulse_period=1000,
            steps_per_frame=100,
            frames=40,
        )
        base.update(kw)
        return cls(**base)


@dataclasses.dataclass
class TaperedChannel(_Scenario):
    """A dense emulsion squeezed through a convergent nozzle into a thin channel.

    The wide section (height ``wide_height``, length ``wide_length``) starts
    packed with droplets of diameter ``droplet_diameter`` on a hexagonal
    lattice with ``gap`` lu films (jittered by ``jitter`` lu with ``seed``);
    the walls converge linearly over ``taper_length`` to a straight channel
    of height ``narrow_height``. Continuous phase enters at the left at
    ``u_inlet``; the outlet is at the right.
    """

    nx: int = 950
    ny: int = 500
    u_inlet: float = 0.008
    wide_height: int = 460
    wide_length: int = 360
    taper_length: int = 200
    narrow_height: int = 90
    droplet_diameter: float = 34.0
    gap: float = 3.5
    jitter: float = 0.8
    A: float = 0.08
    A_h: float = 0.12
    h_min: float = 5.0
    steps_per_frame: int = 200
    frames: int = 150

    name = "tapered"
    minima = _Scenario.minima | {"wide_height": 1, "narrow_height": 1, "wide_length": 1, "droplet_diameter": 1.0}

    def check_geometry(self) -> None:
        if self.wide_height > self.ny - 2:
            raise ValueError(f"wide_height = {self.wide_height}: must be at most ny - 2 = {self.ny - 2}")
        if self.narrow_height > self.wide_height:
            raise ValueError(f"narrow_height = {self.narrow_height}: must be at most wide_height = {self.wide_height}")
        if self.wide_length + self.taper_length >= self.nx - 1:
            raise ValueError(
                f"wide_length + taper_length = {self.wide_length + self.taper_length}: "
                f"must be less than nx - 1 = {self.nx - 1}"
            )

    def half_height(self) -> np.ndarray:
        """Half-height of the fluid region at each column (lu)."""
        x = np.arange(self.nx, dtype=float)
        t = np.clip((x - self.wide_length) / self.taper_length, 0.0, 1.0)
        return (self.wide_height + t * (self.narrow_height - self.wide_height)) / 2.0

    def solid(self) -> np.ndarray:
        y = np.arange(self.ny, dtype=float)[:, None] - (self.ny - 1) / 2.0
        s = np.abs(y) > self.half_height()[None, :]
        s[0] = s[-1] = True
        return s

    def droplet_centres(self):
        """Centres (x, y) of the initial hexagonal packing in the wide section (lu)."""
        rng = np.random.default_rng(self.seed)
        r = self.droplet_diameter / 2
        pitch = self.droplet_diameter + self.gap
        y_top = (self.ny - self.wide_height) / 2 + self.gap / 2 + r
        y_bot = (self.ny + self.wide_height) / 2 - self.gap / 2 - r
        centres = []
        for j, cy in enumerate(np.arange(y_top, y_bot + 1e-9, pitch * math.sqrt(3) / 2)):
            x0 = 6 + r + (pitch / 2) * (j % 2)
            for cx in np.arange(x0, self.wide_length - r, pitch):
                centres.append((cx, cy))
        centres = np.array(centres)
        centres += rng.uniform(-self.jitter, self.jitter, centres.shape)
        return centres

    def initial_phase(self) -> np.ndarray:
        c = self.droplet_centres()
        phi = tanh_disks(self.shape, c, np.full(len(c), self.droplet_diameter / 2))
        phi[self.solid()] = -1.0
        return phi

    def initial_area_fraction(self) -> float:
        """Dispersed area / fluid area in the wide section at the start."""
        phi = self.initial_phase()
        wide = ~self.solid()
        wide[:, self.wide_length :] = False
        return float(((phi > 0) & wide).sum() / wide.sum())

    @classmethod
    def quick(cls, **kw):
        base = dict(
            nx=360,
            ny=180,
            wide_height=160,
            wide_length=150,
            taper_length=90,
            narrow_height=50,
            droplet_diameter=22.0,
            gap=3.5,
            u_inlet=0.01,
            A=0.1,
            A_h=0.15,
            steps_per_frame=100,
            frames=40,
        )
        base.update(kw)
        return cls(**base)


SCENARIOS = {"simple": SimpleChannel, "tapered": TaperedChannel}

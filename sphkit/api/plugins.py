"""One small base class per plugin kind.

A plugin is a plain class with a ``name``, an ``Options`` pydantic model (its parameters,
validated with ``extra="forbid"``), a one-line ``description`` and a ``citation``. The core
never imports a concrete plugin: it finds classes through :mod:`sphkit.engine.registry`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.probes import Probe
    from sphkit.api.state import Simulation

KINDS = ("kernel", "rheology", "scheme", "boundary", "body", "scene")


class Options(BaseModel):
    """Base of every plugin's options model: unknown keys are errors, never ignored."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class NoOptions(Options):
    """For plugins without parameters."""


class Plugin:
    """Common attributes of every plugin class."""

    kind: ClassVar[str] = ""
    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    citation: ClassVar[str] = ""
    Options: ClassVar[type[Options]] = NoOptions

    def __repr__(self) -> str:
        return f"<{self.kind} plugin {self.name!r}: {self.description} [{self.citation}]>"


class Kernel(Plugin):
    """A 2D smoothing kernel W(r, h) = sigma2d / h**2 * f(r / h), zero for r >= support * h.

    ``f`` and ``df`` (its derivative in q = r/h) must be numba-jitted scalar functions; the core
    inlines them into the pair loops it builds per kernel
    (:func:`sphkit.sph.kernel_ops.kernel_ops`).
    They must be exactly zero for q >= support (several pair loops add the Verlet-skin pairs
    without testing r, relying on it) and are best written without branches on q (e.g.
    ``max(2 - q, 0) ** 3``): in loops that test r < support a branchy cubic spline was 1.3
    times slower (benchmarks/bench_pair_loops.py).
    """

    kind = "kernel"
    support: ClassVar[float] = 2.0
    sigma2d: ClassVar[float] = 1.0
    f: ClassVar[Callable[[float], float]]
    df: ClassVar[Callable[[float], float]]


class Rheology(Plugin):
    """Apparent dynamic viscosity mu (Pa s) as a function of the shear rate (1/s).

    ``Options`` is the parameter model; ``viscosity`` must be vectorised, finite and positive
    at shear rate 0 and at very large rates. Set ``needs_strain_rate = False`` when mu does not
    depend on the shear rate, so assembly skips the strain-rate stage.
    """

    kind = "rheology"
    needs_strain_rate: ClassVar[bool] = True

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: Options) -> np.ndarray:
        raise NotImplementedError

    @classmethod
    def constant_viscosity(cls, params: Options) -> float | None:
        """mu if it does not depend on the shear rate, else None."""
        if cls.needs_strain_rate:
            return None
        return float(np.asarray(cls.viscosity(np.zeros(1), params))[0])


@dataclass(frozen=True)
class Stage:
    """One entry of a pipeline as ``sphkit plan`` prints it."""

    name: str
    terms: tuple[str, ...] = ()
    note: str = ""


class Scheme(Plugin):
    """A time integrator for the fluid. Instances are built per simulation by assembly."""

    kind = "scheme"
    #: boundary plugin names this scheme can work with (empty: any)
    supported_boundaries: ClassVar[tuple[str, ...]] = ()
    #: whether the scheme moves rigid bodies (calls the body stage); assembly refuses
    #: [[bodies]] for a scheme that does not
    supports_bodies: ClassVar[bool] = False
    #: whether, in scenes with bodies, the scheme's pressure and viscous terms are the volume
    #: (V = m / rho) forms; the body stage then sums their reaction on body particles
    volume_forms: ClassVar[bool] = False
    #: Verlet skin of the neighbour list as a fraction of the kernel support, used unless
    #: the config sets run.neighbor_skin: the trade between pairs per loop and rebuilds
    neighbor_skin: ClassVar[float] = 0.1

    def __init__(self, options: Options, sim: Simulation) -> None:
        self.options = options
        self.sim = sim

    @classmethod
    def stages(cls, options: Options, needs: Needs) -> list[Stage]:
        """The stages one step runs for a scene with these needs (for ``sphkit plan``)."""
        raise NotImplementedError

    @classmethod
    def fields(cls, options: Options, needs: Needs) -> tuple[str, ...]:
        """Per-particle fields the scheme allocates beyond the base set."""
        return ()

    def initialise(self) -> None:
        """Called once before the first step (initial pressure, wall state ...)."""

    def time_step(self) -> float:
        """The stable time step (s) for the current state."""
        raise NotImplementedError

    def step(self, dt: float) -> None:
        """Advance the simulation state by dt seconds."""
        raise NotImplementedError

    def speed_limit(self) -> float:
        """A speed (m/s) that no particle may exceed in a sound run; inf if none."""
        return float("inf")

    def diagnostics(self) -> dict[str, float]:
        """Scalars recorded per output frame (solver iterations, density error ...)."""
        return {}

    def step_diagnostics(self) -> dict[str, float]:
        """Scalars of the step just taken (solver iterations, residual ...), recorded for
        every step on the output's ``step`` dimension as ``step_<name>``; {} (the default)
        records nothing. Keep it cheap: it is called after every step."""
        return {}


class Boundary(Plugin):
    """Wall treatment: how many layers of wall particles to make and how to set their state."""

    kind = "boundary"

    def __init__(self, options: Options, sim: Simulation) -> None:
        self.options = options
        self.sim = sim

    @classmethod
    def wall_layers(cls, options: Options, support_over_dx: float) -> int:
        """Rows of wall particles a scene must lay behind each wall surface."""
        raise NotImplementedError

    #: how wall density is obtained: "extrapolated" (set from fluid each step by ``update``)
    #: or "continuity" (integrated by the scheme like fluid density)
    wall_density: ClassVar[str] = "extrapolated"

    def update(self) -> None:
        """Set wall particles' p, rho and viscous velocity from the current fluid state."""


class Body(Plugin):
    """A rigid body made of the body particles of one scene block, translated as one piece.

    Options must have a ``body`` field naming the scene's body block it moves. Each step the
    body stage gives :meth:`advance` the fluid force on the body (N per m of width) and the
    body returns its velocity (m/s) for the coming step; rotation is not modelled.
    """

    kind = "body"

    def __init__(self, options: Options, sim: Simulation, mass: float,
                 centroid: np.ndarray) -> None:
        self.options = options
        self.sim = sim
        self.mass = mass  # kg per m of width
        self.start = np.array(centroid, dtype=float)  # m
        self.displacement = np.zeros(2)  # m, since t = 0
        self.velocity = np.zeros(2)  # m/s

    def advance(self, t: float, dt: float, force: np.ndarray) -> np.ndarray:
        """Velocity over [t, t + dt] given the fluid force at t (N/m); updates the state."""
        raise NotImplementedError


@dataclass
class Block:
    """Particles a scene lays out: positions (n, 2) in m and what they are.

    ``vel`` (m/s, (n, 2)) is the particles' initial velocity, the one the scheme moves them
    with: a wall block given a ``vel`` translates. ``wall_velocity`` (m/s; (2,) for the whole
    block or (n, 2) per particle, wall blocks only) is the velocity of a wall's surface that
    the boundary plugin imposes on the fluid (no-slip) while the particles stay in place:
    a lid or a belt. It should be tangential to the wall, since a wall that does not move
    cannot take fluid through its surface. Assembly stores it in the per-particle field
    ``wall_velocity``, allocated only when some block sets it.
    """

    pos: np.ndarray
    kind: str  # "fluid", "wall" or "body"
    material: str = ""
    vel: np.ndarray | None = None
    pressure: np.ndarray | None = None
    body: str = ""  # label of a body block, matched by a [[bodies]] entry's ``body``
    density: float | None = None  # kg/m^3, for body blocks
    wall_velocity: np.ndarray | tuple[float, float] | None = None  # m/s, wall blocks only


@dataclass
class SceneSetup:
    """Everything a scene produces: particles, the domain, periodicity, probes, scales.

    ``domain`` is ((xmin, xmax), (ymin, ymax)) in m; a particle outside it is a blow-up.
    ``periodic`` gives, per axis, the periodic interval or None.
    ``velocity_scale`` (m/s) and ``length_scale`` (m) set weakly-compressible sound speeds.
    """

    blocks: list[Block]
    domain: tuple[tuple[float, float], tuple[float, float]]
    dx: float
    velocity_scale: float
    length_scale: float
    periodic: tuple[tuple[float, float] | None, tuple[float, float] | None] = (None, None)
    probes: list[Probe] = field(default_factory=list)
    attrs: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SceneContext:
    """What a scene may know about the rest of the config when it lays out particles."""

    wall_layers: int
    h_over_dx: float
    materials: tuple[str, ...]
    densities: dict[str, float] = field(default_factory=dict)  # kg/m^3 by material
    gravity: tuple[float, float] = (0.0, -9.81)  # m/s^2
    #: Pa s by material; None where the viscosity depends on the shear rate
    viscosities: dict[str, float | None] = field(default_factory=dict)

    def density(self, material: str) -> float:
        """Reference density (kg/m^3) of a material the config defines."""
        from sphkit.api.errors import ConfigError

        if material not in self.densities:
            raise ConfigError(f"scene material {material!r} is not defined by any "
                              f"[[materials]] table; defined: {', '.join(self.materials)}")
        return self.densities[material]


class Scene(Plugin):
    """Geometry and probes. A scene makes particles; it never steps them."""

    kind = "scene"

    @classmethod
    def build(cls, options: Options, ctx: SceneContext) -> SceneSetup:
        raise NotImplementedError

    @classmethod
    def dx(cls, options: Options) -> float:
        """Initial particle spacing (m) of this scene's options."""
        return float(options.dx)


@dataclass(frozen=True)
class Needs:
    """What a scene requires, derived once by assembly; schemes build their step from it."""

    viscous: bool
    strain_rate: bool
    multi_material: bool
    bodies: bool
    periodic: tuple[bool, bool]
    walls: bool

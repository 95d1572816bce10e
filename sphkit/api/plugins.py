"""One small base class per plugin kind.

A plugin is a plain class with a ``name``, an ``Options`` pydantic model (its parameters,
validated with ``extra="forbid"``), a one-line ``description`` and a ``citation``. The core
never imports a concrete plugin: it finds classes through :mod:`sphkit.engine.registry`.

The data contract between plugins is declared here, never inferred from names: a scheme
lists the :class:`Requirement` s it has of the boundary and the bodies (fields such as
``vel_wall``, capabilities such as ``wall_density:extrapolated``), the per-particle fields it
allocates (:meth:`Scheme.fields`) and the stages its step runs (:meth:`Scheme.stages`);
boundaries and bodies declare what they ``provides`` and their ``capabilities``. Assembly
checks the requirements before it allocates anything, and ``sphkit plan`` prints the same
stage list that :class:`Scheme` builds once per run and its ``step`` runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol

import numpy as np
from pydantic import ConfigDict, Field

from sphkit.api.errors import InstabilityError, PluginError
from sphkit.api.strict import NumbersNotBooleans

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.probes import Probe
    from sphkit.api.state import Simulation

KINDS = ("kernel", "rheology", "scheme", "boundary", "body", "scene", "transform",
         "probe")
#: a time step below this fraction of ``run.end_time`` is time that does not advance (more
#: than 1e12 steps): refused before a run and stopped during one. Not larger: a fluid at
#: rest at a power law's viscosity cap (1e6 Pa s) starts a 5 ms Couette run at 2.8e-12 s =
#: 5.6e-10 end_time and then adapts (tests/test_extremes.py)
DT_FLOOR_FRACTION = 1e-12


class Options(NumbersNotBooleans):
    """Base of every plugin's options model: unknown keys are errors, never ignored, a
    float option given as inf or NaN is refused (a default may still be inf), and a number
    option refuses true / false (:class:`sphkit.api.strict.NumbersNotBooleans`)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True,
                              allow_inf_nan=False)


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


#: a value a plugin keeps for a continued run: an array, a number, a bool or None
RestartValue = np.ndarray | float | int | bool | None


class Restartable:
    """What a stepping plugin (scheme, boundary, body) keeps between steps beyond the
    particle fields, so that a run continued from a frame (``sphkit run --continue``) equals
    the run that was never stopped, bit for bit.

    The engine saves every per-particle field (``ParticleSet.fields``, in row order), the
    neighbour list, the time, the step count and the schedules by itself; a plugin names
    only the instance attributes that change during a run and are read by later steps (a
    carried time-step bound, a solver's warm start, a body's displacement). List them in
    ``restart_attributes`` (each an array, a number, a bool or None); override
    :meth:`restart_state` and :meth:`restore_state` for state of another form. The default,
    no attribute, is correct for a plugin whose steps depend only on the particle fields
    and on what it computed when it was built or in ``initialise`` (a continued run builds
    the plugins and initialises them from the scene again, then restores the saved state).
    """

    #: names of the instance attributes saved at every frame and restored on continuation
    restart_attributes: ClassVar[tuple[str, ...]] = ()

    def restart_state(self) -> dict[str, RestartValue]:
        """The state to save at a frame, by name (copies: later steps must not change it)."""
        out: dict[str, RestartValue] = {}
        for name in self.restart_attributes:
            value = getattr(self, name)
            out[name] = np.array(value, copy=True) if isinstance(value, np.ndarray) else value
        return out

    def restore_state(self, state: dict[str, RestartValue]) -> None:
        """Set the state saved by :meth:`restart_state` (a KeyError names a missing entry)."""
        for name in self.restart_attributes:
            setattr(self, name, state[name])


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


#: 1 / sqrt(2): |D| = sqrt(D:D) = gamma_dot / sqrt(2)
INV_SQRT2 = 1.0 / math.sqrt(2.0)


class ShearRateOptions(Options):
    """Base of a shear-rate-dependent rheology's options: which shear rate its formula is
    written in. The core always passes gamma_dot = sqrt(2 D:D) (1/s); :func:`model_rate`
    converts it to the chosen convention. Every shear-rate-dependent built-in uses it."""

    shear_rate: Literal["gamma_dot", "D_norm"] = Field(
        default="gamma_dot",
        description=(
            "which shear rate the formula is written in: 'gamma_dot' = sqrt(2 D:D), 1/s, the "
            "engineering rate (simple shear u = (G y, 0) gives G); 'D_norm' = |D| = "
            "sqrt(D:D) = gamma_dot / sqrt(2), 1/s, as in the reference Carreau-Yasuda ISPH "
            "paper (the formula is then evaluated at gamma_dot / sqrt(2))"),
    )


def model_rate(shear_rate: np.ndarray | float, params: ShearRateOptions) -> np.ndarray:
    """The rate (1/s) a model formula is evaluated at, as a float64 array.

    The core always passes gamma_dot = sqrt(2 D:D); with ``shear_rate = "D_norm"`` this is
    gamma_dot / sqrt(2). Negative input is taken by magnitude; NaN passes through.
    """
    g = np.abs(np.asarray(shear_rate, dtype=np.float64))
    if params.shear_rate == "D_norm":
        g = g * INV_SQRT2
    return g


class Rheology(Plugin):
    """Apparent dynamic viscosity mu (Pa s) as a function of the shear rate (1/s).

    ``Options`` is the parameter model; ``viscosity`` must be vectorised, finite and positive
    at shear rate 0 and at very large rates. Set ``needs_strain_rate = False`` when mu never
    depends on the shear rate; when it is constant only for some parameters (a Newtonian
    limit such as n = 1), override :meth:`constant_viscosity`. Assembly skips the strain-rate
    stage when every material the scene uses has a constant viscosity.
    """

    kind = "rheology"
    needs_strain_rate: ClassVar[bool] = True

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: Options) -> np.ndarray:
        raise NotImplementedError

    @classmethod
    def constant_viscosity(cls, params: Options) -> float | None:
        """mu (Pa s) if, with these parameters, it does not depend on the shear rate, else
        None. The default: ``viscosity`` at rate 0 when ``needs_strain_rate`` is False, None
        otherwise. A model with Newtonian limits returns its constant there, exactly the
        value ``viscosity`` gives at every rate (the conformance kit checks it)."""
        if cls.needs_strain_rate:
            return None
        return float(np.asarray(cls.viscosity(np.zeros(1), params))[0])


class StageClock(Protocol):
    """What :meth:`Scheme.ran` marks a stage on when a run is profiled (the engine's
    :class:`sphkit.engine.profile.StageProfile`)."""

    def enter(self, name: str) -> None:
        """End the section in progress and start the one called ``name``."""


@dataclass(frozen=True)
class Stage:
    """One entry of a scheme's pipeline: what ``sphkit plan`` prints and ``step`` runs.

    ``name`` identifies the stage (a scheme's step asks :meth:`Scheme.runs` by this name and
    reports it with :meth:`Scheme.ran`); ``terms`` are the physical terms it evaluates and
    ``note`` a short remark for the plan.
    """

    name: str
    terms: tuple[str, ...] = ()
    note: str = ""


#: boundary capabilities of the built-ins (any plugin may declare its own strings):
#: wall pressure extrapolated from the fluid by the boundary's ``update``
WALL_EXTRAPOLATED = "wall_density:extrapolated"
#: wall density integrated by the scheme with the continuity equation, pressure from its
#: equation of state (the boundary's ``update`` sets neither)
WALL_CONTINUITY = "wall_density:continuity"
#: ``update`` also sets the pressure and the viscous velocity of body particles
BODY_PARTICLES = "body_particles"
#: the field in which a boundary that provides it keeps the velocity that wall and body rows
#: show the viscous terms (a lid's tangential speed, a no-slip mirror of the fluid ...)
WALL_VELOCITY = "vel_wall"
#: stage names of :meth:`Scheme.walls_and_viscosity` (a scheme lists them in ``stages``)
WALL_STAGE = "wall update"
VISCOSITY_STAGE = "strain rate and viscosity"


@dataclass(frozen=True)
class Requirement:
    """Something a scheme (or the engine) needs from another plugin of the run.

    ``provider`` is the kind that must supply it, ``"boundary"`` or ``"body"``. Either
    ``field``: a per-particle field the provider allocates and keeps current (listed in its
    ``provides``); or ``capability``: one of these strings must be among the provider's
    ``capabilities``. ``purpose`` says what it is for and ``why`` explains a refusal (both
    end up in the error). With ``optional``, the scheme works without it, reading
    ``fallback`` (a field name) instead; assembly then only reports which one it uses.
    """

    provider: Literal["boundary", "body"]
    field: str = ""
    capability: tuple[str, ...] = ()
    purpose: str = ""
    why: str = ""
    optional: bool = False
    fallback: str = ""

    def __post_init__(self) -> None:
        if bool(self.field) == bool(self.capability):
            raise ValueError("a Requirement names a field or capabilities, not both or none")

    def met_by(self, plugin: type[Plugin]) -> bool:
        """Whether a boundary or body class declares what this requirement asks."""
        if self.field:
            return self.field in getattr(plugin, "provides", ())
        return any(c in getattr(plugin, "capabilities", ()) for c in self.capability)

    def describe(self) -> str:
        """``field 'vel_wall'`` or ``capability 'a' or 'b'``, for messages."""
        if self.field:
            return f"field {self.field!r}"
        return "capability " + " or ".join(repr(c) for c in self.capability)


def wall_requirements(*capabilities: str, purpose: str) -> tuple[Requirement, ...]:
    """What a scheme with walls usually asks of the boundary: one of ``capabilities`` for the
    wall pressure (``purpose`` says how it is used), and the boundary's wall velocity
    (:data:`WALL_VELOCITY`) for the viscous terms if it provides one, else the wall rows' own
    ``vel``. Read the chosen field with :meth:`Scheme.wall_velocity`."""
    return (Requirement("boundary", capability=capabilities, purpose=purpose),
            Requirement("boundary", field=WALL_VELOCITY, optional=True, fallback="vel",
                        purpose="the velocity walls show the viscous terms"))


def explicit_stages(needs: Needs, forces: tuple[str, ...], integrator: str = "kdk"
                    ) -> list[Stage]:
    """The stage list of an explicit scheme whose rate evaluation starts with
    :meth:`Scheme.walls_and_viscosity` and then runs one force loop: the neighbour list, the
    wall update (only with walls), the strain rate and viscosity (only when a material needs
    it), ``"forces"`` with the pair ``forces`` it sums, and ``"integrate"`` with
    ``integrator``. A scheme's ``stages`` may return it as it is or extend it."""
    return [Stage("neighbour list", ("verlet_list",)),
            *([Stage(WALL_STAGE, ("boundary plugin",))] if needs.walls else []),
            *([Stage(VISCOSITY_STAGE, ("velocity_gradient", "rheology"))]
              if needs.strain_rate else []),
            Stage("forces", forces), Stage("integrate", (integrator,))]


class Scheme(Plugin, Restartable):
    """A time integrator for the fluid. Instances are built per simulation by assembly."""

    kind = "scheme"
    #: whether the scheme moves rigid bodies (calls the body stage); assembly refuses
    #: [[bodies]] for a scheme that does not
    supports_bodies: ClassVar[bool] = False
    #: default bounds of the run-time health checks, ``{check: (mode, bound)}`` with mode
    #: "off", "warn" or "error" (docs/health.md); a property may compute them from the
    #: options. {}: the engine's defaults. The config's ``[run.health]`` overrides both.
    health_bounds: ClassVar[dict[str, tuple[str, float]]] = {}
    #: Verlet skin of the neighbour list as a fraction of the kernel support, used unless
    #: the config sets run.neighbor_skin: the trade between pairs per loop and rebuilds
    neighbor_skin: ClassVar[float] = 0.1
    #: per-particle fields the base ``__init__`` allocates (name -> shape of one row, () for
    #: a scalar), e.g. the rates a force loop writes; the default :meth:`fields` lists them
    allocates: ClassVar[dict[str, tuple[int, ...]]] = {}
    #: UDUNITS units of the scalars of :meth:`diagnostics` and :meth:`step_diagnostics`,
    #: ``{name: units}`` (e.g. ``{"dt": "s", "ppe_iterations": "1"}``), written as each
    #: output variable's ``units``; a name missing here is written with units "1"
    diagnostic_units: ClassVar[dict[str, str]] = {}

    def __init__(self, options: Options, sim: Simulation) -> None:
        self.options = options
        self.sim = sim
        for name, shape in self.allocates.items():
            sim.particles.add_field(name, shape)
        #: the stages of this run, built once from the method ``sphkit plan`` prints
        self.pipeline: tuple[Stage, ...] = tuple(self.stages(options, sim.needs))
        self._planned = frozenset(st.name for st in self.pipeline)
        #: set to a list to record the stage names each step runs (tests, ``sphkit plan``
        #: checks); None (the default) records nothing
        self.trace: list[str] | None = None
        #: set by the engine when a run is profiled (``run.profile``): :meth:`ran` marks
        #: the start of each stage on it (:mod:`sphkit.engine.profile`); None: no timing
        self.profile: StageClock | None = None

    @classmethod
    def stages(cls, options: Options, needs: Needs) -> list[Stage]:
        """The stages one step runs for a scene with these needs. ``sphkit plan`` prints
        this list and :meth:`__init__` stores it as ``self.pipeline``; ``step`` runs a stage
        only if :meth:`runs` says it is in it."""
        raise NotImplementedError

    @classmethod
    def fields(cls, options: Options, needs: Needs) -> tuple[str, ...]:
        """Per-particle fields the scheme allocates beyond the base set (exactly these:
        tests compare them with a run's particle set). Default: the keys of
        :attr:`allocates`."""
        return tuple(cls.allocates)

    @classmethod
    def body_terms(cls, options: Options, needs: Needs
                   ) -> tuple[Callable[..., float], Callable[..., float]]:
        """The (pressure, viscous) pair terms of the scheme's fluid momentum equation for a
        scene with these needs: two functions of :mod:`sphkit.sph.terms` or of their
        signatures (e.g. ``terms.MASS_FORMS``). The body stage sums their reaction on body
        particles, so the force on a body is always that of the terms the fluid feels.
        Required when ``supports_bodies`` is set."""
        raise PluginError(
            f"scheme {cls.name!r} sets supports_bodies but does not declare body_terms(options, "
            "needs): the body stage sums the reaction of the scheme's pressure and viscous "
            "terms and needs to know which they are (e.g. return sphkit.sph.terms.MASS_FORMS)")

    @classmethod
    def requires(cls, options: Options, needs: Needs) -> tuple[Requirement, ...]:
        """What the scheme needs from the boundary and the bodies of a scene with these
        needs; assembly checks it before allocating anything. Default: nothing."""
        return ()

    def runs(self, stage: str) -> bool:
        """Whether ``stage`` is in this run's pipeline (the stage list the plan prints)."""
        return stage in self._planned

    def ran(self, stage: str, part: str = "") -> None:
        """Mark the start of ``stage`` (call it just before the stage's work): recorded
        while ``trace`` is a list, where a stage missing from the pipeline is an error, so
        the plan cannot omit what a step does; and timed while ``profile`` is set, the
        stage lasting until the next mark. ``part`` names a piece of a stage in the profile
        (e.g. ``ran(PPE, "solve")``: timed as "pressure Poisson equation: solve")."""
        if self.trace is not None:
            if stage not in self._planned:
                raise RuntimeError(f"scheme {self.name!r} ran stage {stage!r}, which its "
                                   f"plan omits (planned: {', '.join(sorted(self._planned))})")
            if not part or not self.trace or self.trace[-1] != stage:
                self.trace.append(stage)
        if self.profile is not None:
            self.profile.enter(f"{stage}: {part}" if part else stage)

    def wall_velocity(self) -> np.ndarray:
        """The (n, 2) velocity (m/s) that wall and body rows show the viscous terms: the
        boundary's :data:`WALL_VELOCITY` field if its class provides it, else ``vel``."""
        ps = self.sim.particles
        provided = WALL_VELOCITY in getattr(type(self.sim.boundary), "provides", ())
        # a boundary allocates what it provides only when the scene has walls
        return ps.fields[WALL_VELOCITY] if provided and WALL_VELOCITY in ps.fields else ps.vel

    def walls_and_viscosity(self) -> tuple[np.ndarray, np.ndarray]:
        """The usual start of a force evaluation: the boundary's ``update`` (stage
        :data:`WALL_STAGE`, run when the pipeline has it), then the viscosity stage
        (:data:`VISCOSITY_STAGE`: strain rates and each material's viscosity, with the walls'
        velocity). Returns (the wall velocity of :meth:`wall_velocity`, the per-particle
        dynamic viscosity ``mu`` in Pa s, or a one-element zero array in an inviscid run)."""
        sim = self.sim
        if self.runs(WALL_STAGE):
            self.ran(WALL_STAGE)
            sim.boundary.update()
        vwall = self.wall_velocity()
        if self.runs(VISCOSITY_STAGE):
            self.ran(VISCOSITY_STAGE)
            sim.viscosity.update(vwall)
        return vwall, sim.particles.mu if sim.needs.viscous else np.zeros(1)

    def initialise(self) -> None:
        """Called once before the first step (initial pressure, wall state ...)."""

    def time_step_limits(self) -> dict[str, float]:
        """Each time-step limit of the scheme at the current state, in s, by name (e.g.
        ``{"acoustic CFL": 1.2e-4, "viscous": 3e-2}``): what ``sphkit plan`` prints, the
        smallest one binding. A scheme that declares them should compute its step from this
        very dict (the default :meth:`time_step` does), so the plan states the formula the
        step uses. {} (the default): not declared; the plan says so and the resource guard
        asks :meth:`time_step` instead."""
        return {}

    def time_step(self) -> float:
        """The stable time step (s) for the current state. Default: the smallest of
        :meth:`time_step_limits`, refused by :meth:`advancing_step` when time would not
        advance."""
        limits = self.time_step_limits()
        if not limits:
            raise NotImplementedError(
                f"scheme {self.name!r} declares neither time_step() nor time_step_limits()")
        name = min(limits, key=limits.__getitem__)
        return self.advancing_step(limits[name], name)

    def advancing_step(self, dt: float, limit: str = "") -> float:
        """``dt`` (s), or an InstabilityError naming the step, the time and the limit when
        it is below :data:`DT_FLOOR_FRACTION` x ``run.end_time`` or too small to change t:
        time that does not advance is an error, not a loop."""
        sim = self.sim
        end = float(sim.config.run.end_time)
        floor = DT_FLOOR_FRACTION * end
        if dt >= floor and sim.t + dt > sim.t:
            return dt
        why = f" ({limit} limit)" if limit else ""
        raise InstabilityError(
            f"time does not advance at step {sim.step}, t = {sim.t:.6g} s: the time step of "
            f"scheme {self.name!r} is dt = {dt:.4g} s{why}, below the floor "
            f"{DT_FLOOR_FRACTION:g} x run.end_time = {floor:.4g} s",
            step=sim.step, time=sim.t, particle=None, quantity="time step")

    def sound_speed(self) -> float | None:
        """The scheme's (artificial) sound speed c0 in m/s, None if it has none (an
        incompressible scheme). ``sphkit plan`` states it with the Mach number."""
        return None

    def numerical_viscosity(self) -> float:
        """The kinematic viscosity (m^2/s) the scheme's stabilisation adds to the physical
        one, e.g. Monaghan's artificial viscosity alpha h c / 8 in 2D; 0 (the default) if
        none. ``sphkit plan`` compares it with the physical viscosity."""
        return 0.0

    def plan_notes(self) -> list[str]:
        """Settings that shape this run, one line each, for ``sphkit plan`` (e.g. how c0 is
        chosen, a density filter). Default: none."""
        return []

    def plan_warnings(self) -> list[str]:
        """Doubts about this run's settings at the current state, one sentence each naming
        the setting (e.g. a sound speed too slow for the scene): printed by ``sphkit plan``
        and warned at the start of a run (:mod:`sphkit.engine.limits`). Default: none."""
        return []

    def step(self, dt: float) -> None:
        """Advance the simulation state by dt seconds."""
        raise NotImplementedError

    def speed_limit(self) -> float:
        """A speed (m/s) that no particle may exceed in a sound run. Default: the
        :meth:`sound_speed` (a particle faster than c0 is a blow-up of a weakly-compressible
        scheme), inf for a scheme without one."""
        c0 = self.sound_speed()
        return float("inf") if c0 is None else float(c0)

    def diagnostics(self) -> dict[str, float]:
        """Scalars recorded per output frame (solver iterations, density error ...)."""
        return {}

    def step_diagnostics(self) -> dict[str, float]:
        """Scalars of the step just taken (solver iterations, residual ...), recorded for
        every step on the output's ``step`` dimension as ``step_<name>``; {} (the default)
        records nothing. Keep it cheap: it is called after every step."""
        return {}


class Boundary(Plugin, Restartable):
    """Wall treatment: how many layers of wall particles to make and how to set their state."""

    kind = "boundary"
    #: per-particle fields this boundary allocates (when the scene has walls) and keeps
    #: current on wall and body rows in ``update``, e.g. ``("vel_wall",)``
    provides: ClassVar[tuple[str, ...]] = ()
    #: what this boundary does, matched by schemes' :class:`Requirement` s: how the wall
    #: pressure is obtained (:data:`WALL_EXTRAPOLATED` or :data:`WALL_CONTINUITY`) and
    #: whether ``update`` also serves body particles (:data:`BODY_PARTICLES`)
    capabilities: ClassVar[tuple[str, ...]] = ()

    def __init__(self, options: Options, sim: Simulation) -> None:
        self.options = options
        self.sim = sim

    @classmethod
    def wall_layers(cls, options: Options, support_over_dx: float) -> int:
        """Rows of wall particles a scene must lay behind each wall surface."""
        raise NotImplementedError

    def initialise(self) -> None:
        """Set wall particles' state at t = 0, once, after the scheme has set the fluid's
        initial pressure and density and before its first force evaluation (default:
        nothing). A boundary whose walls carry their own density (:data:`WALL_CONTINUITY`)
        may set their pressure (Pa) here; the scheme then gives them the density its
        equation of state assigns to that pressure."""

    def update(self) -> None:
        """Set wall particles' p, rho and viscous velocity from the current fluid state."""


class Body(Plugin, Restartable):
    """A rigid body made of the body particles of one scene block, translated as one piece.

    Options must have a ``body`` field naming the scene's body block it moves. Each step the
    body stage gives :meth:`advance` the fluid force on the body (N per m of width) and the
    body returns its velocity (m/s) for the coming step; rotation is not modelled.
    """

    kind = "body"
    #: what the body sets on its particles each step (the body stage gives them its
    #: velocity)
    provides: ClassVar[tuple[str, ...]] = ("vel",)
    #: e.g. ``"fluid_force"``: its motion responds to the fluid force (two-way coupling)
    capabilities: ClassVar[tuple[str, ...]] = ()
    #: the base state every body keeps (a subclass adds its own names)
    restart_attributes: ClassVar[tuple[str, ...]] = ("displacement", "velocity")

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
class CaseInfo:
    """What a transform may know about a study case: its name and its resolved config as
    plain data (:meth:`sphkit.engine.config.Config.to_dict`)."""

    name: str
    config: dict[str, Any]


class Transform(Plugin):
    """Maps a case's probe series into a reference's variables before they are compared
    (e.g. the dam-break front in Koshizuka-Oka's T = t sqrt(2 g / L), Z = z / L).

    A study names a transform by its registered ``name`` (``transform = "dam_break_front"``
    in a reference table); the name is all a study file or a saved study dataset holds, so
    reading either never imports code. ``apply`` receives the abscissa ``x`` (probe_time in
    s for a scalar probe, the point coordinate in m for a profile at one time), the
    ``values`` (in the probe's units) and the :class:`CaseInfo`, and returns the new
    ``(x, values)`` arrays, of one length, in the reference's variables. It must not modify
    its inputs.
    """

    kind = "transform"

    @classmethod
    def apply(cls, x: np.ndarray, values: np.ndarray, case: CaseInfo
              ) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


@dataclass(frozen=True)
class MaterialNeeds:
    """One ``[[materials]]`` entry as assembly sees it: its rheology plugin, whether the scene
    has particles of it, and its viscosity (Pa s) if that does not depend on the shear
    rate (None: the material needs the strain rate)."""

    name: str
    rheology: str
    used: bool
    constant_mu: float | None

    @property
    def needs_strain_rate(self) -> bool:
        """Only a material the scene uses, at a rate-dependent viscosity, needs it."""
        return self.used and self.constant_mu is None


@dataclass(frozen=True)
class Needs:
    """What a scene requires, derived once by assembly; schemes build their step from it.

    ``viscous``: some used material has mu > 0 or a rate-dependent mu; ``strain_rate``: some
    used material's mu depends on the shear rate; ``bodies``: the scene has body particles
    (their density differs from the fluid's); ``moving_bodies``: the config has
    ``[[bodies]]`` that move them (the body stage runs); ``sliding_walls``: some wall block
    sets a ``wall_velocity`` (a lid: the surface moves, the particles stay); ``materials``:
    per material.
    """

    viscous: bool
    strain_rate: bool
    multi_material: bool
    bodies: bool
    periodic: tuple[bool, bool]
    walls: bool
    moving_bodies: bool = False
    sliding_walls: bool = False
    materials: tuple[MaterialNeeds, ...] = ()

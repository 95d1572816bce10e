"""Explicit three-step incompressible SPH, the reference paper's scheme (section 2.5).

1. u* = u_t + g dt.
2. From u*: strain rate and viscosity (the viscosity stage and each material's rheology),
   Shao-Lo viscous acceleration (21), u** = u* + a_visc dt, x* = x_t + u** dt.
3. rho* at x*, the pressure Poisson equation (37) with the Shao-Lo Laplacian (38) and p = 0 on
   free-surface particles, u_{t+1} = u** - dt (grad p / rho*)  (40)-(42),
   x_{t+1} = x_t + dt/2 (u_{t+1} + u_t)  (43)-(44).
Time step (45)-(47): dt = alpha min(h / u_max, h^2 rho / mu_max), plus sqrt(h / |g|) so that a
fluid starting at rest gets a finite step. See docs/schemes/isph.md.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import Field

from sphkit.api.errors import ConfigError, SolverError
from sphkit.api.particles import BODY, FLUID, WALL
from sphkit.api.plugins import WALL_EXTRAPOLATED, Needs, Options, Requirement, Scheme, Stage
from sphkit.sph.stability import (
    acceleration_limit,
    advective_limit,
    finite,
    monaghan_viscosity,
    shear_viscosity,
    viscous_limit,
)
from sphkit.sph.terms import MomentumTerms
from sphkit_plugins.schemes._isph_loops import (
    EXTRAPOLATION_ROW,
    LAPLACE_ROW,
    continuity_loop,
    continuity_step_loop,
    correct,
    drift,
    max_norm,
    momentum_terms,
    number_density_loop,
    predict,
    pressure_gradient_loop,
    shepard_density_loop,
    touches_loop,
    viscous_loop,
    wall_impact_loop,
)

if TYPE_CHECKING:  # pragma: no cover
    from sphkit_plugins.schemes._isph_ppe import SolveResult

#: largest shifting diffusivity D = A h |u| dt, in h^2: the shift is an explicit diffusion
#: step of the particle concentration, and A = 10 at alpha = 0.25 (D = 2.5 h^2) made the
#: Taylor-Green run at L/100 unstable in 15 steps (the shift overshoots the disorder it
#: corrects); 0.5 h^2 ran it
SHIFT_DMAX = 0.5
TIMERS = ("neighbours", "viscosity", "density", "assembly", "solve", "correction")

#: why walls whose density follows the continuity equation are refused
CONTINUITY_WHY = (
    "Walls whose density follows the continuity equation get their pressure from it through "
    "a weakly-compressible equation of state; isph_three_step has no equation of state "
    "(pressure is the solution of the Poisson equation), and giving the walls one would bring "
    "back the acoustic time-step limit (dt ~ h / c0) that an incompressible scheme exists to "
    "avoid, while walls solved in the Poisson equation without an equation of state are what "
    "scheme.wall_pressure = 'ppe' does with a boundary that extrapolates.")

#: the stages of a step, as the plan prints them and ``step`` asks for them
BODIES = "bodies"
NEIGHBOURS = "neighbour list"
BODY_FORCE = "body force"
WALLS = "wall velocity"
STRAIN_RATE = "strain rate and viscosity"
VISCOUS = "viscous step"
PREDICTOR = "predictor"
DENSITY = "density"
PPE = "pressure Poisson equation"
PROJECTION = "projection"
#: the field the boundary must provide: the velocity walls show the viscous terms
WALL_VELOCITY = "vel_wall"
#: scheme.alpha clean on the L/6 dam-break map of docs/stability.md (flagged from 0.63 there,
#: every mapped case flagged from 0.77): the limit is case dependent (docs/stability/limits.json)
MEASURED_STABLE_ALPHA = 0.6


class PPEOptions(Options):
    solver: Literal["bicgstab", "cg", "gmres", "direct", "jacobi"] = Field(
        "bicgstab", description="bicgstab, cg, gmres (scipy, preconditioned), direct "
        "(sparse LU) or jacobi (the paper's explicit iteration, eq. 39)")
    preconditioner: Literal["aggregation", "jacobi", "ilu", "amg", "none"] = Field(
        "aggregation", description="preconditioner of the Krylov solvers: aggregation "
        "(sphkit's compiled aggregation multigrid, one W-cycle), jacobi (inverse diagonal), "
        "ilu (scipy's spilu), amg (pyamg's smoothed aggregation; needs pyamg) or none")
    tolerance: float = Field(1e-4, gt=0, lt=1,
                             description="relative residual ||b - Ax|| / ||b|| to reach")
    max_iterations: int = Field(
        1000, ge=1, description="iteration cap (Krylov iterations, Jacobi sweeps)")
    fail_residual: float = Field(
        1e-2, gt=0, description="a solve whose relative residual exceeds this stops the run "
        "with a SolverError; between tolerance and this bound it is reported and the run goes "
        "on")
    warm_start: bool = Field(True, description="start from the last step's pressure")
    multigrid_rebuild_every: int = Field(
        4, ge=1, description="bicgstab with the aggregation preconditioner: build the "
        "multigrid hierarchy on one solve in this many and reuse its coarse levels under the "
        "current matrix in between (1: build it for every solve, as cg and gmres do); it is "
        "rebuilt sooner when a solve takes more than 2 iterations over the first one on it")
    gmres_restart: int = Field(30, ge=2, description="restart length of gmres")
    ilu_drop_tolerance: float = Field(1e-4, gt=0, description="drop tolerance of ilu")
    ilu_fill_factor: float = Field(10.0, ge=1, description="fill factor of ilu")


class FreeSurfaceOptions(Options):
    method: Literal["density", "divergence", "both"] = Field(
        "density", description="flag free-surface particles by the density ratio (48), by "
        "the divergence of position, or by either")
    density_ratio: float = Field(
        0.95, gt=0, lt=1, description="beta_f of (48): free surface where the summation "
        "density is below beta_f times its full-support value")
    divergence: float = Field(
        1.5, gt=0, lt=2, description="free surface where div r is below this (2 in the bulk "
        "of a 2D fluid)")
    gradient: Literal["mirror", "plain", "fit"] = Field(
        "mirror", description="pressure gradient of a surface particle: mirror (eqs. 49-51, "
        "its neighbours' terms doubled), plain (eq. 40 with p = 0), or fit (particles on or "
        "next to the surface: least-squares linear fit of the solved pressures around them)")
    closed_domain: Literal["auto", "off"] = Field(
        "auto", description="auto: a fluid that fills its domain (periodic axes and walls all "
        "round, every lattice cell of the room it can reach occupied at the start, e.g. "
        "Taylor-Green or a full channel) has no free surface: no particle is flagged, the "
        "pressure level is held at the mean of the scene's initial pressure and the "
        "continuity density keeps the domain's volume; off: the detector runs everywhere")


class ISPHOptions(Options):
    alpha: float = Field(0.25, gt=0, lt=1,
                         description="time-step safety factor of eq. 45, 0 < alpha < 1")
    density: Literal["summation", "continuity"] = Field(
        "continuity", description="rho* at x*: kernel summation, or the continuity "
        "equation (31) carried from step to step")
    wall_pressure: Literal["extrapolated", "ppe"] = Field(
        "extrapolated", description="extrapolated: wall rows of the PPE are the Adami (2012) "
        "extrapolation (hydrostatic term included); ppe: the paper's edge particles are "
        "solved in the PPE and dummy particles copy their edge particle's pressure")
    density_relaxation: float = Field(
        1.0, ge=0, le=1, description="continuity density only: the share of the density "
        "error carried into rho* (1: the paper's (31) and (37) as written; 0: every step "
        "starts from rho_0, making (37) a velocity-divergence source)")
    strain_rate_gradient: Literal["standard", "renormalised", "renormalised_fluid"] = Field(
        "standard", description="velocity gradient the strain rate (and so a rate-dependent "
        "viscosity) is taken from: standard: the SPH sum; renormalised: corrected by the "
        "Bonet & Lok (1999) matrix over every neighbour, walls with their extrapolated "
        "velocity; renormalised_fluid: corrected over fluid neighbours only")
    pressure_gradient: Literal["auto", "symmetric", "corrected"] = Field(
        "auto", description="form of grad p / rho in the correction: symmetric (eq. 40, "
        "conserves momentum), corrected (renormalised, first-order consistent), or auto: "
        "corrected with several densities (materials, rigid bodies), where the symmetric "
        "volume form's p_a sum_b V_b grad W term turns the fall g dt^2 of x* towards the "
        "bed into an upward kick (Heinrich at dx 0.02 m blew up), symmetric otherwise")
    density_filter: int = Field(
        1, ge=0, description="continuity density only: Shepard re-initialisation of the "
        "density every this many steps (0: never); removes the particle-scale noise that the "
        "approximate projection cannot correct")
    artificial_viscosity: float = Field(
        0.0, ge=0, le=1, description="Monaghan alpha of an artificial viscosity added to the "
        "viscous step (0: off), for comparison with wcsph at equal dissipation")
    artificial_speed_factor: float = Field(
        10.0, gt=0, description="the artificial viscosity's speed c over the scene's "
        "velocity scale (wcsph's sound_speed_factor, so equal alpha means equal dissipation)")
    eta: float = Field(0.1, gt=0, le=1, description="eta / h of eqs. 21 and 38")
    ppe: PPEOptions = Field(default_factory=PPEOptions,
                            description="pressure Poisson solver")
    free_surface: FreeSurfaceOptions = Field(default_factory=FreeSurfaceOptions,
                                             description="free-surface detection")
    shifting: float | None = Field(
        None, ge=0, le=20, description="particle shifting coefficient A of Lind et al. "
        "(2012), with the velocity carried to the shifted position (0: off); None: 10 in a "
        "closed domain (free_surface.closed_domain), where the particles of a vortex flow "
        "would otherwise gather along the stretching lines until the run fails, and 0 "
        "otherwise. Particles on or next to a free surface are not shifted")
    max_dt: float | None = Field(None, gt=0, description="upper bound on the step, s")
    speed_limit_factor: float = Field(
        10.0, gt=1, description="blow-up bound: this times the scene's velocity scale, m/s")


def lattice_number_density(kernel, h_over_dx: float) -> float:
    """sum_b W_ab dx^2 over an infinite square lattice (self included): the full-support
    summation density over rho_0 of a particle of mass rho_0 dx^2 (1.0034 for the cubic
    spline at h = 1.5 dx)."""
    f = kernel.f
    n = int(math.ceil(kernel.support * h_over_dx)) + 1
    s = 0.0
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            q = math.hypot(i, j) / h_over_dx
            if q < kernel.support:
                s += f(q)
    return kernel.sigma2d / h_over_dx**2 * s


class ISPHThreeStep(Scheme):
    """Explicit three-step ISPH: body force, viscous step, then pressure projection from the
    Poisson equation solved as a sparse linear system."""

    name = "isph_three_step"
    description = "explicit three-step incompressible SPH (Shao-Lo PPE, sparse solvers)"
    citation = ("Shao & Lo (2003), Adv. Water Resour. 26:787-800; the reference paper's "
                "section 2.5 (REFERENCE.md)")
    Options = ISPHOptions
    supports_bodies = True
    # The list is rebuilt at x* in every step anyway (x* is up to alpha h from x_t), and
    # x_{t+1} lies within dt^2 |a| / 2 of x* (~1e-3 dx in the dam break), so a thin skin
    # keeps one build per step with 9% fewer pairs in every loop than wcsph's 0.1 (0.02: 14%
    # fewer, but 30% more builds while the dam-break foot accelerates at ~25 g).
    neighbor_skin = 0.05
    #: carried between steps: the acceleration bound of the next time step, the last and
    #: the proposed step, tau, counters, and the last PPE starting guess (the PPE's own
    #: reuse state is added by :meth:`restart_state`)
    restart_attributes = ("_amax", "dt_last", "_tau", "_dt_proposed", "_unconverged",
                          "n_surface", "ppe_guess")

    def restart_state(self) -> dict:
        """The attributes of ``restart_attributes`` and the multigrid reuse state of the
        PPE (``ppe.*``), whose kept hierarchy shapes the next solves' bits."""
        return {**super().restart_state(),
                **{f"ppe.{k}": v for k, v in self.ppe.restart_state().items()}}

    def restore_state(self, state: dict) -> None:
        super().restore_state(state)
        self.ppe.restore_state({k[4:]: v for k, v in state.items() if k.startswith("ppe.")})
    diagnostic_units = {"dt": "s", "density_error": "1", "free_surface_particles": "1",
                        **{f"ppe_{k}": "1" for k in ("iterations", "iterations_mean",
                                                     "iterations_max", "residual",
                                                     "residual_max", "unconverged")}}

    @classmethod
    def stages(cls, options: ISPHOptions, needs: Needs) -> list[Stage]:
        st = [Stage(NEIGHBOURS, ("verlet_list",), "checked at x_t and at x*"),
              Stage(BODY_FORCE, ("gravity",), "u* = u_t + g dt")]
        if needs.moving_bodies:
            st.insert(0, Stage(BODIES, ("body plugins", "body_force"),
                               "moved over the step with the last step's fluid force"))
        if needs.walls:
            st.append(Stage(WALLS, ("boundary plugin",)))
        if needs.strain_rate:
            gradient = ("velocity_gradient" if options.strain_rate_gradient == "standard"
                        else f"velocity_gradient_{options.strain_rate_gradient}")
            st.append(Stage(STRAIN_RATE, (gradient, "rheology")))
        if needs.viscous or options.artificial_viscosity > 0:
            terms = ("viscous_shao_lo",) if needs.viscous else ()
            if options.artificial_viscosity > 0:
                terms += ("artificial_viscosity",)
            st.append(Stage(VISCOUS, terms, "u** = u* + a dt, x*"))
        else:
            st.append(Stage(PREDICTOR, (), "u** = u*, x* = x_t + u** dt"))
        st.append(Stage(DENSITY, (options.density, "free_surface_" +
                                  options.free_surface.method)))
        ppe_terms = ["laplacian_shao_lo", f"{options.ppe.solver}"]
        if options.ppe.solver in ("bicgstab", "cg", "gmres"):
            ppe_terms.append(f"precond_{options.ppe.preconditioner}")
        if needs.walls:
            ppe_terms.append(f"walls_{options.wall_pressure}")
        st.append(Stage(PPE, tuple(ppe_terms)))
        st.append(Stage(PROJECTION, ("pressure_gradient", options.free_surface.gradient),
                        "u_{t+1}, x_{t+1} = x_t + dt (u_{t+1} + u_t) / 2"))
        if options.shifting:
            st.append(Stage("particle shifting", ("lind_2012",)))
        return st

    @staticmethod
    def _multiphase(needs: Needs) -> bool:
        """Several densities (materials, or rigid bodies whose particles carry the body's):
        the volume forms of the viscous term, the Laplacian and the pressure gradient."""
        return bool(needs.multi_material or needs.bodies)

    @classmethod
    def body_terms(cls, options: ISPHOptions, needs: Needs) -> MomentumTerms:
        """The pressure and viscous terms of the viscous step and the projection
        (``_isph_loops.momentum_terms``): with bodies always the volume forms."""
        return momentum_terms(cls._multiphase(needs))

    @classmethod
    def requires(cls, options: ISPHOptions, needs: Needs) -> tuple[Requirement, ...]:
        """With walls: a wall pressure extrapolated from the fluid by the boundary (the
        walls' rows of the Poisson equation), and the boundary's wall velocity."""
        if not needs.walls:
            return ()
        return (
            Requirement("boundary", capability=(WALL_EXTRAPOLATED,), why=CONTINUITY_WHY,
                        purpose="walls whose pressure the boundary extrapolates from the "
                                "fluid: the wall rows of the Poisson equation"),
            Requirement("boundary", field=WALL_VELOCITY,
                        purpose="the velocity walls show the viscous terms, the strain rate "
                                "and the body stage"),
        )

    @classmethod
    def fields(cls, options: ISPHOptions, needs: Needs) -> tuple[str, ...]:
        out = ["pos_t", "vel_t", "acc", "grad_p", "u_prime", "number_density", "div_r",
               "n_fluid", "free_surface", "p_fixed", "fit", "wall_normal"]
        if options.density == "continuity":
            out.append("rho_t")
        if needs.walls:
            out += ["edge_id", "is_edge", "rho_edge"]
        return tuple(out)

    # -- construction ------------------------------------------------------------------------
    def __init__(self, options: ISPHOptions, sim) -> None:
        super().__init__(options, sim)
        needs = sim.needs
        self._bodies = self.runs(BODIES)
        self._walls = self.runs(WALLS)
        self._strain = self.runs(STRAIN_RATE)
        if self._strain:
            sim.viscosity.use_gradient(options.strain_rate_gradient)
        if needs.bodies and options.wall_pressure == "ppe":
            raise ConfigError(
                "scheme.wall_pressure = 'ppe' with rigid bodies ([[bodies]]): body particles "
                "have no edge/dummy rows; use wall_pressure = 'extrapolated' (the default), "
                "which gives walls and body particles the Adami extrapolation rows")
        ps = sim.particles
        for name in ("pos_t", "vel_t", "acc", "grad_p"):
            ps.add_field(name, (2,))
        if options.density == "continuity":
            ps.add_field("rho_t")
        ps.add_field("number_density")
        ps.add_field("div_r")
        ps.add_field("free_surface", dtype=np.bool_, fill=False)
        ps.add_field("n_fluid", dtype=np.int64, fill=0)
        self.eta2 = (options.eta * sim.h) ** 2
        self.c_lattice = lattice_number_density(sim.kernel, sim.config.kernel.h_over_dx)
        artificial = options.artificial_viscosity > 0
        self.c_art = float(options.artificial_speed_factor * sim.setup.velocity_scale)
        self.multiphase = self._multiphase(needs)
        self._viscous = (viscous_loop(sim.kernel, needs.viscous, artificial, self.multiphase)
                         if self.runs(VISCOUS) else None)
        self._mu_dummy = np.zeros(len(sim.particles))
        self._numdens = number_density_loop(sim.kernel)
        self._continuity = continuity_loop(sim.kernel) if options.density == "continuity" \
            else None
        self._gradient = pressure_gradient_loop(sim.kernel, self.multiphase)
        #: the renormalised gradient (pressure_gradient = 'corrected', or 'auto' with
        #: several densities)
        self.corrected_gradient = (options.pressure_gradient == "corrected"
                                   or (options.pressure_gradient == "auto"
                                       and self.multiphase))
        self._touches = touches_loop(sim.kernel)
        ps.add_field("p_fixed", dtype=np.bool_, fill=False)
        ps.add_field("fit", dtype=np.bool_, fill=False)
        self._no_fit = np.zeros(len(ps), dtype=np.bool_)
        self._shepard = shepard_density_loop(sim.kernel)
        self._continuity_step = continuity_step_loop(sim.kernel)
        from sphkit_plugins.schemes._isph_ppe import PressureSystem  # scipy.sparse: lazily

        self.ppe = PressureSystem(sim.kernel, options.ppe, multiphase=self.multiphase)
        if options.ppe.solver == "cg" and (needs.walls or needs.multi_material):
            raise ConfigError(
                "scheme.ppe.solver = 'cg': conjugate gradients need a symmetric matrix, and "
                "this scene's Poisson matrix is not symmetric (wall rows are extrapolations "
                "or copies of edge particles, and unequal masses make c_ab != c_ba); allowed "
                "here: bicgstab, gmres, direct, jacobi")
        self._wall_mode = options.wall_pressure if needs.walls else None
        ps.add_field("u_prime", (2,))
        ps.add_field("wall_normal", (2,))
        if self._wall_mode is not None:
            self._setup_walls()
            self._impact = wall_impact_loop(sim.kernel)
            if self._wall_mode == "extrapolated" and options.density == "summation":
                raise ConfigError(
                    "scheme.density = 'summation' with scheme.wall_pressure = 'extrapolated': "
                    "the extrapolated walls carry the body force's push in the hydrostatic "
                    "term of their pressure rows, and a summation density at x* would count "
                    "the fluid's fall towards the walls a second time; use density = "
                    "'continuity' with these walls, or wall_pressure = 'ppe' (the paper's edge "
                    "particles) with summation")
        self._setup_closed()
        self.timers = dict.fromkeys(TIMERS, 0.0)
        self._frame: list[SolveResult] = []
        self._unconverged = 0
        self.last: SolveResult | None = None
        #: the starting guess (warm start) of the last PPE solve, in the order of the
        #: unknowns of ``self.ppe``: with the assembled system it reproduces that solve
        self.ppe_guess: np.ndarray | None = None
        self.n_surface = 0
        self.dt_last = math.nan
        self._amax = 0.0  # largest fluid acceleration of the last step, m/s^2
        self._dt_proposed: float | None = None  # the last time_step(), until a step uses it
        self._tau = math.nan

    def _setup_closed(self) -> None:
        """Whether the fluid fills its domain (``self.closed``), and the particle shifting
        that follows from it (``self.shift_coef``, 0: off)."""
        o = self.options
        sim = self.sim
        ps = sim.particles
        self.closed = False
        if o.free_surface.closed_domain == "auto":
            from sphkit_plugins.schemes._isph_walls import fills_domain

            self.closed = fills_domain(ps.pos[ps.solids()], ps.pos[ps.indices(FLUID)],
                                       sim.dx, sim.setup.periodic)
        self.shift_coef = (10.0 if self.closed else 0.0) if o.shifting is None \
            else float(o.shifting)
        self._shift = None
        if self.shift_coef > 0:
            from sphkit_plugins.schemes._isph_shift import shift_loop

            self._shift = shift_loop(sim.kernel)
            self._near_surface = np.zeros(len(ps), dtype=np.bool_)

    def _setup_walls(self) -> None:
        """Edge/dummy split of the paper's walls and wall normals; stored per particle (the
        edge as a particle id), so they follow every reordering."""
        from sphkit_plugins.schemes._isph_walls import wall_geometry

        ps = self.sim.particles
        walls = ps.indices(WALL)
        fluid = ps.indices(FLUID)
        geo = wall_geometry(ps.pos[walls], ps.pos[fluid], self.sim.dx)
        ps.add_field("edge_id", dtype=np.int64, fill=-1)[walls] = ps.id[walls[geo.edge_of]]
        ps.add_field("is_edge", dtype=np.bool_, fill=False)[walls] = geo.is_edge
        ps.wall_normal[walls] = geo.normal
        ps.add_field("rho_edge")

    # -- helpers -----------------------------------------------------------------------------
    def _rows_of_ids(self, ids: np.ndarray) -> np.ndarray:
        ps = self.sim.particles
        key = ps.version
        if getattr(self, "_inv_key", None) != key:
            inv = np.empty(len(ps), dtype=np.int64)
            inv[ps.id] = np.arange(len(ps))
            self._inv, self._inv_key = inv, key
        return self._inv[ids]

    def _rho_ref_per_mass(self) -> float:
        """rho_0 / m (1/m^2): the density at rest with full kernel support over the mass."""
        scale = 1.0 / self.sim.dx**2
        return scale * self.c_lattice if self.options.density == "summation" else scale

    def _rho_ref(self, rows: np.ndarray) -> np.ndarray:
        """The density a particle of ``rows`` has at rest with full kernel support."""
        return self.sim.particles.m[rows] * self._rho_ref_per_mass()

    def _set_wall_density(self) -> None:
        """Walls and body particles: rho = m / dx^2 (volume dx^2; a body's own density)."""
        ps = self.sim.particles
        walls = ps.solids()
        if len(walls):
            ps.rho[walls] = self._rho_ref(walls)

    def _tick(self, name: str, t0: float) -> float:
        t1 = time.perf_counter()
        self.timers[name] += t1 - t0
        return t1

    # -- Scheme API --------------------------------------------------------------------------
    def initialise(self) -> None:
        """Reference densities on fluid and walls; the scene's initial pressure is the first
        PPE's starting guess."""
        sim = self.sim
        ps = sim.particles
        fluid = ps.indices(FLUID)
        ps.rho[fluid] = self._rho_ref(fluid)
        self._set_wall_density()
        vwall = ps.vel
        if self._walls:
            sim.boundary.update()
            vwall = ps.fields[WALL_VELOCITY]
            self._set_wall_density()
        if self._strain:
            sim.viscosity.update(vwall)  # so that the first time step sees the viscosity
        self._density_pass()
        self._flag_surface()
        # the first step's acceleration bound (eq. 45's sqrt(h / a) term) from the scene's
        # initial pressure, not |g| alone: a dam break's foot starts at 90 g (L/56), and
        # with |g| the first step was 6x the second, with a 3.8% density error
        self._amax = self._initial_acceleration()

    def _initial_acceleration(self) -> float:
        """max |g - grad p / rho| (m/s^2) over fluid particles for the initial pressure (0
        if it is zero everywhere)."""
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        fluid = ps.indices(FLUID)
        if len(fluid) == 0 or not np.any(ps.p):
            return 0.0
        grad = np.zeros_like(ps.pos)
        self._gradient(fluid, ps.free_surface, self.options.free_surface.gradient == "mirror",
                       self.corrected_gradient, self._no_fit,
                       ps.p_fixed, ps.pos, ps.rho, ps.p, ps.m, nb.start, nb.index, sim.h,
                       nb.px, nb.py, grad)
        a = np.asarray(sim.gravity, dtype=float) - grad[fluid]
        return float(np.sqrt(np.max(np.sum(a * a, axis=1))))

    def time_step_limits(self) -> dict[str, float]:
        """alpha h / u_max (advective), alpha sqrt(h / a_max) (acceleration; a_max is the
        largest fluid acceleration of the last step, at least |g|; before the first step
        that of the initial pressure), alpha h^2 / nu_max (viscous, nu_max including the
        artificial viscosity's equivalent alpha_art h c / 8) (eqs. 45-47), and
        ``max_dt`` when set; with none finite (a fluid at rest without gravity or
        viscosity), alpha h / U of the scene's velocity scale U."""
        sim = self.sim
        ps = sim.particles
        h = sim.h
        alpha = self.options.alpha
        vmax = max_norm(ps.vel, ps.indices(FLUID))
        a = max(float(np.hypot(*sim.gravity)), self._amax)
        nu = sim.viscosity.max_kinematic() if sim.viscosity is not None else 0.0
        nu += monaghan_viscosity(self.options.artificial_viscosity, h, self.c_art)
        # alpha times the bare limits, in the order of operations the step always used
        limits = finite({"advective (alpha)": alpha * advective_limit(1.0, h, vmax),
                         "acceleration": alpha * acceleration_limit(1.0, h, a),
                         "viscous": alpha * viscous_limit(1.0, h, nu),
                         "scheme.max_dt": self.options.max_dt or math.inf})
        if not limits:
            limits["at rest: alpha h / U"] = advective_limit(
                alpha, h, max(sim.setup.velocity_scale, 1e-12))
        return limits

    def time_step(self) -> float:
        """The smallest of :meth:`time_step_limits`, kept for the step that uses it."""
        limits = self.time_step_limits()
        name = min(limits, key=limits.__getitem__)
        dt = self.advancing_step(limits[name], name)
        self._dt_proposed = dt
        return dt

    def numerical_viscosity(self) -> float:
        """The artificial viscosity's kinematic equivalent in a shear flow, alpha_art h c / 16
        (2D), m^2/s (:func:`sphkit.sph.stability.shear_viscosity`); the viscous limit uses the
        full alpha_art h c / 8 it reaches on approaching pairs."""
        return shear_viscosity(self.options.artificial_viscosity, self.sim.h, self.c_art)

    def plan_notes(self) -> list[str]:
        o = self.options
        if o.density == "summation":
            dens = "density: kernel summation at x* (no relaxation or filter)"
        else:
            filt = (f"Shepard filter every {o.density_filter} step(s)" if o.density_filter
                    else "no Shepard filter")
            dens = (f"density: continuity, scheme.density_relaxation = "
                    f"{o.density_relaxation:g} (share of the density error carried into "
                    f"rho*), scheme.density_filter = {o.density_filter} ({filt})")
        notes = [dens]
        if self.corrected_gradient:
            why = (" (auto: several densities)" if o.pressure_gradient == "auto" else "")
            notes.append(f"pressure gradient: renormalised (corrected){why}")
        if self.shift_coef:
            notes.append(f"particle shifting A = {self.shift_coef:g}")
        if o.artificial_viscosity:
            notes.append(f"artificial viscosity alpha = {o.artificial_viscosity:g} with c = "
                         f"{self.c_art:.4g} m/s")
        return notes

    def plan_warnings(self) -> list[str]:
        """scheme.alpha past :data:`MEASURED_STABLE_ALPHA` (docs/stability.md)."""
        a = self.options.alpha
        if a <= MEASURED_STABLE_ALPHA:
            return []
        return [f"scheme.alpha = {a:g} is past {MEASURED_STABLE_ALPHA}, the largest value "
                "found clean on the dam break of docs/stability.md (L/6; flagged from 0.63, "
                "and every case flagged from 0.77; the landslide from 0.25-0.35 and "
                "Taylor-Green from 0.14-0.23 at their coarse resolutions): expect "
                "density-error health warnings"]

    def speed_limit(self) -> float:
        return self.options.speed_limit_factor * max(self.sim.setup.velocity_scale, 1e-12)

    def step(self, dt: float) -> None:
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        t0 = time.perf_counter()
        # tau: the step this step would have been had the runner not cut it short to land on
        # an output time (the step time_step() proposed, else the last step, else dt)
        proposed = self._dt_proposed
        if proposed is None:
            proposed = self.dt_last if math.isfinite(self.dt_last) else dt
        self._tau = max(dt, proposed)
        self._dt_proposed = None
        stage = sim.body_stage if self._bodies else None
        if stage is not None:
            self.ran(BODIES)
            # body velocity over this step from the last step's force; the body moves to its
            # end-of-step position first, so the pressure solve sees it there
            stage.advance(sim.t, dt, stage.last_force)
            bodies = ps.indices(BODY)
            ps.pos[bodies] += dt * ps.vel[bodies]
            ps.u_prime[bodies] = ps.vel[bodies]
            nb.wrap(ps.pos)
        self.ran(NEIGHBOURS)
        nb.update(ps)
        t0 = self._tick("neighbours", t0)
        fluid = ps.indices(FLUID)
        ps.pos_t[:] = ps.pos
        ps.vel_t[:] = ps.vel
        if self._continuity is not None:
            ps.rho_t[:] = ps.rho
        # 1.-2. u* = u_t + g dt, then viscosity and u** = u* + a_visc dt, x* = x_t + u** dt.
        # The body force's increment g dt is uniform, so the viscous terms and the strain rate
        # of u* equal those of u_t except at walls, where a no-slip wall would drag the
        # increment (a fluid at rest beside a side wall would be pulled up by ~nu g dt / dx^2
        # every step): the walls see u_t, and a_visc is evaluated on u_t.
        vwall = ps.vel
        if self._walls:
            self.ran(WALLS)
            sim.boundary.update()
            vwall = ps.fields[WALL_VELOCITY]
            self._set_wall_density()
        if self._strain:
            self.ran(STRAIN_RATE)
            sim.viscosity.update(vwall)
        self.ran(BODY_FORCE)
        self.ran(VISCOUS if self._viscous is not None else PREDICTOR)
        if self._viscous is not None:
            mu = ps.mu if sim.needs.viscous else self._mu_dummy
            self._viscous(fluid, ps.pos, ps.vel, vwall, ps.rho, ps.m, mu, ps.kind, nb.start,
                          nb.index, sim.h, nb.px, nb.py, self.eta2,
                          self.options.artificial_viscosity, self.c_art, ps.acc)
        # u** = u_t + dt (a_visc + g), and u' = u** - g dt: what the walls' Neumann term sees
        # (the hydrostatic term carries g)
        predict(fluid, ps.vel, ps.acc, self._viscous is not None, dt, float(sim.gravity[0]),
                float(sim.gravity[1]), ps.u_prime)
        if self._continuity is not None:
            self._continuity_star(dt, fluid)
        drift(fluid, ps.pos, ps.vel, dt)
        nb.wrap(ps.pos)
        t0 = self._tick("viscosity", t0)
        # 3. density at x*, PPE, projection
        self.ran(NEIGHBOURS)
        nb.update(ps)
        t0 = self._tick("neighbours", t0)
        fluid = ps.indices(FLUID)
        self.ran(DENSITY)
        self._density_pass()
        self._flag_surface()
        t0 = self._tick("density", t0)
        self.ran(PPE, "assembly")
        self._pressure(dt)
        self.ran(PROJECTION)
        t0 = time.perf_counter()
        mode = self.options.free_surface.gradient
        if mode == "fit":
            self._touches(fluid, ps.p_fixed, ps.pos, nb.start, nb.index, sim.h, nb.px, nb.py,
                          ps.fit)
        self._gradient(fluid, ps.free_surface, mode == "mirror",
                       self.corrected_gradient,
                       ps.fit if mode == "fit" else self._no_fit, ps.p_fixed, ps.pos, ps.rho,
                       ps.p, ps.m, nb.start, nb.index, sim.h, nb.px, nb.py, ps.grad_p)
        if stage is not None:  # the fluid's pressure and viscous force on each body, at x*
            stage.forces(ps.vel_wall if sim.needs.walls else ps.vel, self.eta2)
        dv = correct(fluid, ps.vel, ps.grad_p, ps.pos, ps.pos_t, ps.vel_t, dt)
        nb.wrap(ps.pos)
        if self._continuity is not None:
            self._continuity_after(dt, fluid)
        if self._shift is not None:
            self._apply_shifting(dt, fluid)
        self._amax = dv / dt
        self._tick("correction", t0)
        self.dt_last = dt

    def _continuity_star(self, dt: float, fluid: np.ndarray) -> None:
        """rho* = rho_0 + relax (rho_t - rho_0) + dt drho/dt(u**) at x_t, eq. (31); edge
        particles (wall_pressure = 'ppe') start from rho_0 every step (never updated)."""
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        rows = fluid
        if self._wall_mode == "ppe":
            walls = ps.indices(WALL)
            rows = np.concatenate([fluid, walls[ps.is_edge[walls]]])
        drho = np.zeros(len(ps))
        vel = ps.vel
        if self._wall_mode == "extrapolated":
            # the hydrostatic term of the wall rows carries the body force into the walls
            vel = ps.u_prime
        self._continuity(rows, ps.pos, vel, ps.rho, ps.m, nb.start, nb.index, sim.h,
                         nb.px, nb.py, drho)
        rho0 = self._rho_ref(rows)
        # the carried density error is corrected at the rate of a full step (dt / tau of it
        # in a step the runner cut short), so the pressure does not scale with 1 / dt
        relax = self.options.density_relaxation * dt / self._tau
        rho_star = rho0 + relax * (ps.rho[rows] - rho0) + dt * drho[rows]
        ps.rho[fluid] = rho_star[: len(fluid)]
        if self._wall_mode == "ppe":
            ps.rho_edge[rows[len(fluid):]] = rho_star[len(fluid):]

    def _continuity_after(self, dt: float, fluid: np.ndarray) -> None:
        """rho_{t+1} = rho_t + dt drho/dt((u_t + u_{t+1}) / 2): the density follows the
        velocity that moves the particles (evaluated on the pair list at x*); body
        neighbours count with their velocity over the step, static walls with 0;
        free-surface particles are reset to rho_0 (see continuity_step_loop). Then the
        Shepard filter every ``density_filter`` steps."""
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        self._continuity_step(fluid, ps.pos, ps.vel, ps.vel_t, ps.kind, ps.rho_t, ps.m,
                              ps.free_surface, self._rho_ref_per_mass(), dt, nb.start,
                              nb.index, sim.h, nb.px, nb.py, ps.rho)
        k = self.options.density_filter
        if k and (self.sim.step + 1) % k == 0:
            out = ps.rho.copy()
            self._shepard(fluid, ps.pos, ps.rho, ps.m, ps.kind, ps.material, nb.start,
                          nb.index, sim.h, nb.px, nb.py, out)
            ps.rho[fluid] = out[fluid]
        if self.closed:
            # the fluid's volume is the domain's: the pressure cannot correct a uniform
            # compression (its source has no mean), so the density is held to it
            vol = ps.m[fluid] / ps.rho[fluid]
            ps.rho[fluid] *= vol.sum() / (ps.m[fluid] / self._rho_ref(fluid)).sum()

    def _apply_shifting(self, dt: float, fluid: np.ndarray) -> None:
        """Lind et al. (2012) shifting of the fluid particles not on or next to the free
        surface, dr = -D grad C, D = min(A h |u| dt, SHIFT_DMAX h^2) (at most 0.1 h), with u
        carried to the new position by u += (dr . grad) u (see _isph_shift.py)."""
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        rows = fluid
        if self.n_surface:
            near = self._near_surface
            if len(near) != len(ps):
                near = self._near_surface = np.zeros(len(ps), dtype=np.bool_)
            self._touches(fluid, ps.free_surface, ps.pos, nb.start, nb.index, sim.h, nb.px,
                          nb.py, near)
            rows = fluid[~near[fluid]]
        dr = np.empty((len(rows), 2))
        du = np.empty((len(rows), 2))
        self._shift(rows, ps.pos, ps.vel, ps.rho, ps.m, nb.start, nb.index, sim.h, nb.px,
                    nb.py, sim.dx, self.shift_coef, dt, SHIFT_DMAX * sim.h**2, 0.1 * sim.h, dr, du)
        ps.vel[rows] += du
        ps.pos[rows] += dr
        nb.wrap(ps.pos)

    def _density_pass(self) -> None:
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        self._numdens(ps.pos, ps.rho, ps.m, ps.kind, nb.start, nb.index, sim.h, nb.px, nb.py,
                      ps.number_density, ps.div_r, ps.n_fluid)
        if self.options.density == "summation":
            fluid = ps.indices(FLUID)
            ps.rho[fluid] = ps.m[fluid] * ps.number_density[fluid]

    def _flag_surface(self) -> None:
        ps = self.sim.particles
        o = self.options.free_surface
        fluid = ps.indices(FLUID)
        surf = np.zeros(len(fluid), dtype=bool)
        if self.closed:  # a fluid that fills its domain has no free surface
            ps.free_surface[:] = False
            self.n_surface = 0
            return
        if o.method in ("density", "both"):
            full = ps.m[fluid] / self.sim.dx**2 * self.c_lattice
            surf |= ps.m[fluid] * ps.number_density[fluid] < o.density_ratio * full
        if o.method in ("divergence", "both"):
            surf |= ps.div_r[fluid] < o.divergence
        ps.free_surface[:] = False
        ps.free_surface[fluid] = surf
        self.n_surface = int(surf.sum())

    # -- the pressure Poisson equation -------------------------------------------------------
    def _pressure(self, dt: float) -> None:
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        t0 = time.perf_counter()
        n = len(ps)
        fluid = ps.indices(FLUID)
        # body particles are walls that move: extrapolation rows like the walls
        walls = ps.solids() if self._wall_mode == "extrapolated" else ps.indices(WALL)
        col = np.full(n, -1, dtype=np.int64)
        rowtype = np.zeros(n, dtype=np.int8)
        pfix = np.zeros(n)
        interior = fluid[~ps.free_surface[fluid]]
        pinned = -1
        if len(interior) == len(fluid) and len(fluid):
            # no free surface: the pressure level is free; pin one particle at its last value
            pinned = int(fluid[np.argmin(ps.id[fluid])])
            pfix[pinned] = ps.p[pinned]
            interior = interior[interior != pinned]
        rowtype[interior] = LAPLACE_ROW
        owners = [interior]
        dummies = edge_rows = None
        # wall particles take part where they have fluid neighbours and a full kernel support
        # (walls and fluid); above the water line they are free-surface particles (p = 0)
        beta = self.options.free_surface.density_ratio
        full = ps.number_density[walls] * sim.dx**2 >= beta * self.c_lattice
        if self._wall_mode is not None:
            wetted = ps.n_fluid[walls] > 0
            if self._wall_mode == "extrapolated":
                solved = walls[wetted & full]
                rowtype[solved] = EXTRAPOLATION_ROW
                explicit = walls[wetted & ~full]
            else:
                edge = ps.is_edge[walls]
                solved = walls[edge & wetted & full]
                rowtype[solved] = LAPLACE_ROW
                explicit = walls[edge & wetted & ~full]
                dummies = walls[~edge]
                edge_rows = self._rows_of_ids(ps.edge_id[dummies])
            owners.append(solved)
            if len(explicit):
                self._impact(explicit, ps.pos, ps.vel, ps.rho, ps.p, ps.kind, ps.wall_normal,
                             nb.start, nb.index, sim.h, nb.px, nb.py, float(sim.gravity[0]),
                             float(sim.gravity[1]), dt, pfix)
        rowpart = np.sort(np.concatenate(owners)) if len(owners) > 1 else owners[0]
        col[rowpart] = np.arange(len(rowpart))
        if dummies is not None:
            col[dummies] = col[edge_rows]
            pfix[dummies] = pfix[edge_rows]
        src = np.zeros(n)
        laplace = rowpart[rowtype[rowpart] == LAPLACE_ROW]
        ref = self._rho_ref(laplace)
        rho_star = ps.rho[laplace]
        if self._wall_mode == "ppe":
            # edge particles: their own rho*, summation at x* or continuity from rho_0
            wall_rows = ps.kind[laplace] != FLUID
            if self.options.density == "summation":
                rho_star = np.where(wall_rows, ps.m[laplace] * ps.number_density[laplace],
                                    rho_star)
            else:
                rho_star = np.where(wall_rows, ps.rho_edge[laplace], rho_star)
        # (37) with rho_0 dt^2 -> rho_0 dt tau, tau = max(dt, last dt): a step the runner cuts
        # short to land on an output time must not correct a density error in that short
        # time (the correction velocity would scale as 1/dt)
        src[laplace] = (rho_star - ref) / (ref * dt * self._tau)
        if pinned >= 0:
            src[interior] -= src[interior].mean()
        # every row in pascals: the Laplace rows times rho_0 h^2 (scale-free solves, see
        # PressureSystem.assemble)
        scale = np.where(rowtype[rowpart] == LAPLACE_ROW,
                         self._rho_ref(rowpart) * sim.h * sim.h, 1.0)
        self.ppe.assemble(rowpart, rowtype, col, pfix, src, ps.pos, ps.rho, ps.m, ps.kind,
                          nb.start, nb.index, sim.h, nb.px, nb.py, self.eta2,
                          float(sim.gravity[0]), float(sim.gravity[1]), ids=ps.id[rowpart],
                          row_scale=scale)
        t0 = self._tick("assembly", t0)
        self.ran(PPE, "solve")
        x = ps.p[rowpart].copy()
        self.ppe_guess = x.copy()
        res = self.ppe.solve(x)
        self._tick("solve", t0)
        level = float(ps.p[fluid].mean()) if pinned >= 0 else 0.0
        ps.p[:] = pfix
        ps.p[rowpart] = x
        if pinned >= 0:
            # no free surface: the level is free; keep the mean fluid pressure of the last
            # step (in a closed domain the scene's initial mean) rather than one particle's
            # value, which wanders with that particle's noise (pinning one particle: 12.9%
            # Taylor-Green energy error at L/50 against 3.7% with the mean kept)
            shift = level - float(ps.p[fluid].mean())
            ps.p[rowpart] += shift
            ps.p[pinned] += shift
        ps.p_fixed[:] = True
        ps.p_fixed[rowpart] = False
        if dummies is not None and len(dummies):
            ps.p_fixed[dummies] = ps.p_fixed[edge_rows]
        if dummies is not None and len(dummies):
            ps.p[dummies] = ps.p[edge_rows]
        self._record(res, dt)

    def _record(self, res: SolveResult, dt: float) -> None:
        sim = self.sim
        o = self.options.ppe
        self.last = res
        self._frame.append(res)
        if not np.isfinite(res.residual) or res.residual > o.fail_residual:
            raise SolverError(
                f"pressure Poisson solve failed at step {sim.step + 1}, t = {sim.t + dt:.6g} s: "
                f"relative residual {res.residual:.3g} after {res.iterations} iterations of "
                f"{o.solver} (tolerance {o.tolerance:g}, failure bound scheme.ppe."
                f"fail_residual = {o.fail_residual:g}). " + self._solve_advice())
        if not res.converged:
            self._unconverged += 1
            if self._unconverged == 1 or self._unconverged % 100 == 0:
                warnings.warn(
                    f"isph_three_step: PPE not converged at step {sim.step + 1} (t = "
                    f"{sim.t + dt:.6g} s): {res.iterations} iterations, relative residual "
                    f"{res.residual:.3g} > tolerance {o.tolerance:g} "
                    f"({self._unconverged} such steps so far)", RuntimeWarning, stacklevel=2)

    def _solve_advice(self) -> str:
        """Only the remedies that mended the failing solves of
        benchmarks/ppe_failure_advice.py (jacobi with 50 sweeps, bicgstab without or with a
        Jacobi preconditioner and 5-10 iterations, dam break L/12): ten times the
        iterations, the aggregation preconditioner and the direct solver each did; a smaller
        scheme.alpha (0.1, 0.05) did in none, so it is not advised."""
        o = self.options.ppe
        if not np.isfinite(self.last.residual):
            return ("The residual is not finite: the state was not finite before the solve "
                    "(see the run's last frames).")
        tips = [f"raise scheme.ppe.max_iterations (now {o.max_iterations})"]
        if o.solver in ("bicgstab", "cg", "gmres") and o.preconditioner != "aggregation":
            tips.append("use scheme.ppe.preconditioner = 'aggregation'")
        elif o.solver == "jacobi":
            tips.append("use scheme.ppe.solver = 'bicgstab' (its aggregation preconditioner)")
        if o.solver != "direct":
            tips.append("use scheme.ppe.solver = 'direct' (sparse LU)")
        return tips[0][0].upper() + "; or ".join(tips)[1:] + "."

    # -- output ------------------------------------------------------------------------------
    def density_error(self) -> float:
        """max |rho - rho_0| / rho_0 over fluid particles (summation: over particles not on
        the free surface, measured at the current positions, relative to the full-support
        value of the kernel)."""
        _, err = self.relative_density_errors()
        return float(err.max()) if len(err) else 0.0

    def relative_density_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and |rho - rho_0| / rho_0 of the particles :meth:`density_error` maximises
        (for the density health check, per material)."""
        sim = self.sim
        ps = sim.particles
        fluid = ps.indices(FLUID)
        if self.options.density == "continuity":
            rho0 = self._rho_ref(fluid)
            return fluid, np.abs(ps.rho[fluid] - rho0) / rho0
        nb = sim.neighbors
        sigma = np.empty(len(ps))
        divr = np.empty(len(ps))
        nf = np.empty(len(ps), dtype=np.int64)
        nb.update(ps)
        fluid = ps.indices(FLUID)
        self._numdens(ps.pos, ps.rho, ps.m, ps.kind, nb.start, nb.index, sim.h, nb.px, nb.py,
                      sigma, divr, nf)
        inner = fluid[~ps.free_surface[fluid]]
        ratio = sigma[inner] * sim.dx**2 / self.c_lattice
        return inner, np.abs(ratio - 1.0)

    @property
    def health_bounds(self) -> dict[str, tuple[str, float]]:
        """Default health bounds (sphkit.engine.health): density error 5 % (the L/24 dam
        break example's largest frame, at the wall impact, is 1.8-4.1 % depending on the
        step sequence, docs/health.md), PPE residual 10x the tolerance. Disorder off: the
        projection does not push close pairs apart, so sound dam breaks have 19-33 % of the
        fluid with a neighbour closer than dx / 2 (docs/health.md)."""
        return {"density_error": ("warn", 0.05),
                "ppe_residual": ("warn", max(10.0 * self.options.ppe.tolerance, 1e-6)),
                "disorder": ("off", 0.05)}

    def step_diagnostics(self) -> dict[str, float]:
        """The step just taken: dt (s), PPE iterations and true relative residual, number
        of free-surface particles."""
        res = self.last
        return {"dt": float(self.dt_last),
                "ppe_iterations": float(res.iterations) if res else math.nan,
                "ppe_residual": float(res.residual) if res else math.nan,
                "free_surface_particles": float(self.n_surface)}

    def diagnostics(self) -> dict[str, float]:
        fr = self._frame
        self._frame = []
        out = {"free_surface_particles": float(self.n_surface),
               "density_error": self.density_error(), "dt": float(self.dt_last)}
        if fr:
            its = np.array([r.iterations for r in fr], dtype=float)
            res = np.array([r.residual for r in fr])
            out.update(ppe_iterations=float(its[-1]), ppe_iterations_mean=float(its.mean()),
                       ppe_iterations_max=float(its.max()), ppe_residual=float(res[-1]),
                       ppe_residual_max=float(res.max()),
                       ppe_unconverged=float(sum(not r.converged for r in fr)))
        else:
            out.update(ppe_iterations=math.nan, ppe_iterations_mean=math.nan,
                       ppe_iterations_max=math.nan, ppe_residual=math.nan,
                       ppe_residual_max=math.nan, ppe_unconverged=0.0)
        return out

"""Weakly-compressible SPH: Tait equation of state, continuity density, physical viscous
term in the Shao-Lo form with per-particle viscosity, optional Monaghan artificial viscosity
and delta-SPH, kick-drift-kick (one force evaluation per step) or two-stage symplectic."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.errors import ConfigError
from sphkit.api.particles import FLUID, WALL
from sphkit.api.plugins import (
    WALL_CONTINUITY,
    WALL_EXTRAPOLATED,
    Needs,
    Options,
    Requirement,
    Scheme,
    Stage,
)
from sphkit.sph.stability import (
    acceleration_limit,
    acoustic_limit,
    finite,
    shear_viscosity,
    viscous_limit,
)
from sphkit.sph.terms import MASS_FORMS, VOLUME_FORMS, WEIGHTED_FORMS, MomentumTerms
from sphkit_plugins.schemes._isph_shift import shift_loop
from sphkit_plugins.schemes._wcsph_loops import (
    force_loop,
    max_speed_and_acceleration,
    renormalisation_loop,
    shift_gradient_loop,
    tait_density_loop,
    tait_pressure_loop,
    transport_loop,
)

#: the stages of a step, as the plan prints them and ``step`` asks for them
BODIES = "bodies"
NEIGHBOURS = "neighbour list"
EOS = "equation of state"
WALLS = "wall update"
STRAIN_RATE = "strain rate and viscosity"
FORCES = "forces"
INTEGRATE = "integrate"
SHIFTING = "particle shifting"
TRANSPORT = "transport velocity"
CORRECTION = "kernel-gradient correction"
#: the field a boundary may provide for the velocity walls show the viscous terms
WALL_VELOCITY = "vel_wall"


#: the largest scheme.cfl found clean on every bracketed stability map of docs/stability.md
#: (dam break L/6 and L/8, Taylor-Green 20 x 20, Carreau-Yasuda landslide at two dx), where
#: the first flagged values lie between 0.555 and 0.65 (docs/stability/limits.json)
MEASURED_STABLE_CFL = 0.525


class WCSPHOptions(Options):
    sound_speed: float | None = Field(
        None, gt=0, description="artificial sound speed c0, m/s (default: "
        "sound_speed_factor x the scene's velocity scale)")
    sound_speed_factor: float = Field(
        10.0, ge=1.0, description="c0 over the scene's velocity scale (Mach ~ 1/factor)")
    gamma: float = Field(7.0, ge=1.0, le=10.0, description="Tait exponent")
    background_pressure: float = Field(0.0, description="added to the Tait pressure, Pa")
    cfl: float = Field(0.25, gt=0, le=1.0,
                       description="acoustic CFL factor: dt <= cfl h / (c0 + u_max)")
    viscous_factor: float = Field(0.125, gt=0, le=1.0,
                                  description="dt <= viscous_factor h^2 rho / mu_max")
    force_factor: float = Field(0.25, gt=0, le=1.0,
                                description="dt <= force_factor sqrt(h / |a|_max)")
    artificial_viscosity: float = Field(
        0.0, ge=0.0, le=1.0, description="Monaghan alpha (0: off)")
    artificial_viscosity_walls: bool = Field(
        True, description="apply the artificial viscosity between fluid and wall/body "
        "particles too (false: between fluid particles only; at a no-slip wall the term "
        "then no longer acts as a bed friction that does not vanish with h, see "
        "docs/validation/dam_break_convergence.md)")
    delta: float = Field(0.0, ge=0.0, le=1.0,
                         description="delta-SPH density diffusion coefficient (0: off; 0.1 usual)")
    shifting: float = Field(
        0.0, ge=0.0, le=10.0,
        description="particle shifting coefficient A of Lind et al. (2012), 0: off, 2: usual; "
        "for flows without a free surface (it pushes surface particles outward)")
    shifting_velocity: bool = Field(
        False, description="carry the velocity to the shifted position, u += (dr . grad) u "
        "with the renormalised gradient (as isph_three_step does)")
    transport_velocity: float = Field(
        0.0, ge=0.0, le=10.0,
        description="background pressure of the transport velocity (Adami, Hu & Adams 2013) "
        "in units of rho0 c0^2, 0: off, 1: Adami's; for flows without a free surface, "
        "kick-drift-kick only")
    gradient_correction: bool = Field(
        False, description="kernel-gradient correction (Bonet & Lok 1999) of the continuity "
        "and pressure terms; not summed in the reaction on rigid bodies")
    viscous_normalisation: bool = Field(
        False, description="divide the viscous term by its second moment on the particle "
        "arrangement (exact Laplacian of a quadratic field on a lattice); not summed in the "
        "reaction on rigid bodies")
    strain_rate_gradient: Literal["standard", "renormalised", "renormalised_fluid"] = Field(
        "standard", description="velocity gradient the strain rate (and so a rate-dependent "
        "viscosity) is taken from: standard: the SPH sum; renormalised: corrected by the "
        "Bonet & Lok (1999) matrix over every neighbour, walls with their extrapolated "
        "velocity; renormalised_fluid: corrected over fluid neighbours only")
    viscous_eta: float = Field(
        0.1, gt=0.0, le=0.5,
        description="eta / h of the r^2 + eta^2 that keeps the viscous and artificial-"
        "viscosity pairs finite (0.1: Morris et al. 1997); it biases the viscous term by "
        "about (eta / r)^2 at every resolution")
    initial_mass: Literal["rest", "density"] = Field(
        "rest", description="fluid masses at the start: rest, m = rho0 V (V the scene's "
        "particle volume, dx^2 on a lattice); density, m = rho(p0) V with the density the "
        "Tait equation gives the scene's initial pressure, so that each particle's volume "
        "m / rho is its lattice cell and the discrete pressure gradient of a hydrostatic "
        "start balances gravity (with rest masses it misses by about 3 p / (rho0 c0^2) of "
        "grad p / rho, 1.5 % at the bottom of a tank at c0 = 10 sqrt(2 g H): "
        "docs/validation/wcsph.md); the transport velocity always uses density")
    momentum_forms: Literal["mass", "volume", "weighted"] = Field(
        "mass", description="pressure and viscous pair terms: mass, m_b (p_a / rho_a^2 + "
        "p_b / rho_b^2) and the Shao-Lo form (one density); volume, V_b (p_a + p_b) / rho_a "
        "and V_b (mu_a + mu_b) / rho_a (Colagrossi & Landrini 2003), for several densities, "
        "since the mass forms give a spurious force across a density jump; weighted, the "
        "density-weighted pair pressure and harmonic-mean viscosity of Adami, Hu & Adams "
        "(2013), for large density ratios (air over water) (docs/validation/two_fluids.md)")
    phase_sound_speed: Literal["equal", "equal_stiffness"] = Field(
        "equal", description="sound speed of each material: equal, c0 for every one "
        "(B = rho0 c0^2 / gamma per material, each at the Mach number of c0); "
        "equal_stiffness, one Tait B for all, that of the densest material used, so a "
        "lighter material's c = c0 sqrt(rho_max / rho0) (Colagrossi & Landrini 2003): the "
        "time step follows the fastest")
    integrator: Literal["kdk", "symplectic"] = Field(
        "kdk", description="kdk: kick-drift-kick, one force evaluation per step; "
        "symplectic: two-stage position-Verlet with two evaluations per step")

    @model_validator(mode="after")
    def _transport_needs_kdk(self) -> WCSPHOptions:
        if self.transport_velocity > 0 and self.integrator != "kdk":
            raise ValueError(
                f"transport_velocity = {self.transport_velocity} needs integrator = 'kdk' "
                f"(the transport velocity is built into the kick-drift-kick step); got "
                f"integrator = '{self.integrator}'")
        return self


class WCSPH(Scheme):
    """Weakly-compressible SPH with the Tait equation p = B((rho/rho0)^gamma - 1),
    B = rho0 c0^2 / gamma."""

    name = "wcsph"
    description = "weakly-compressible SPH (Tait EOS, continuity, Shao-Lo viscosity)"
    citation = "Monaghan (1994), J. Comput. Phys. 110:399-406; Morris et al. (1997)"
    Options = WCSPHOptions
    supports_bodies = True
    # every other quantity a step reads is a particle field (saved by the engine)
    restart_attributes = ("evaluations",)
    diagnostic_units = {"density_error": "1", "sound_speed": "m s-1"}

    @classmethod
    def _terms(cls, options: WCSPHOptions, needs: Needs) -> tuple[str, ...]:
        terms = ["continuity", "pressure_gradient", "gravity"]
        if needs.viscous:
            terms.append("viscous_shao_lo")
        if options.artificial_viscosity > 0:
            terms.append("artificial_viscosity")
        if options.delta > 0:
            terms.append("delta_sph")
        return tuple(terms)

    @classmethod
    def stages(cls, options: WCSPHOptions, needs: Needs) -> list[Stage]:
        evals = 1 if options.integrator == "kdk" else 2
        st = [Stage(NEIGHBOURS, ("verlet_list",), "rebuilt when a particle moves skin/2"),
              Stage(EOS, ("tait",))]
        if needs.moving_bodies:
            st.insert(0, Stage(BODIES, ("body plugins", "body_force")))
        if needs.walls:
            st.append(Stage(WALLS, ("boundary plugin",)))
        if needs.strain_rate:
            gradient = ("velocity_gradient" if options.strain_rate_gradient == "standard"
                        else f"velocity_gradient_{options.strain_rate_gradient}")
            st.append(Stage(STRAIN_RATE, (gradient, "rheology")))
        if options.gradient_correction or options.viscous_normalisation:
            st.append(Stage(CORRECTION, ("renormalisation_matrix", "laplacian_moment")))
        st.append(Stage(FORCES, cls._terms(options, needs), f"{evals} evaluation(s) per step"))
        if options.transport_velocity > 0:
            st.append(Stage(TRANSPORT, ("transport_stress", "transport_background")))
        st.append(Stage(INTEGRATE, (options.integrator,)))
        if options.shifting > 0:
            st.append(Stage(SHIFTING, ("lind_2012", "velocity_taylor")
                            if options.shifting_velocity else ("lind_2012",)))
        return st

    @classmethod
    def body_terms(cls, options: WCSPHOptions, needs: Needs) -> MomentumTerms:
        """The pressure and viscous terms the force loop inlines and whose reaction the body
        stage sums: the mass forms (``terms.MASS_FORMS``), the volume
        forms (``terms.VOLUME_FORMS``) or the density-weighted ones
        (``terms.WEIGHTED_FORMS``), by ``momentum_forms``."""
        return {"mass": MASS_FORMS, "volume": VOLUME_FORMS,
                "weighted": WEIGHTED_FORMS}[options.momentum_forms]

    @classmethod
    def requires(cls, options: WCSPHOptions, needs: Needs) -> tuple[Requirement, ...]:
        """With walls: a wall pressure extrapolated by the boundary or a wall density
        integrated here by continuity; the boundary's wall velocity for the viscous terms
        if it provides one (else the wall particles' own velocity)."""
        if not needs.walls:
            return ()
        return (
            Requirement("boundary", capability=(WALL_EXTRAPOLATED, WALL_CONTINUITY),
                        purpose="the wall pressure: extrapolated from the fluid by the "
                                "boundary, or from a wall density integrated by continuity "
                                "and the Tait equation"),
            Requirement("boundary", field=WALL_VELOCITY, optional=True, fallback="vel",
                        purpose="the velocity walls show the viscous terms"),
        )

    @classmethod
    def fields(cls, options: WCSPHOptions, needs: Needs) -> tuple[str, ...]:
        extra = ("vel_half", "rho_half") if options.integrator == "kdk" else (
            "pos_start", "vel_start", "rho_start")
        if options.transport_velocity > 0:
            extra = (*extra, "dvel", "acc_bg")
        if options.gradient_correction or options.viscous_normalisation:
            extra = (*extra, "kinv", "lnorm")
        if options.momentum_forms != "mass" and needs.walls and needs.multi_material:
            extra = (*extra, "vol_wall")  # each wall's lattice volume, m^2
        return ("acc", "drho", *extra)

    def __init__(self, options: WCSPHOptions, sim) -> None:
        super().__init__(options, sim)
        ps = sim.particles
        needs = sim.needs
        setup = sim.setup
        self.c0 = float(options.sound_speed or options.sound_speed_factor * setup.velocity_scale)
        self._check_sound_speed(sim)
        #: sound speed of each material (m/s) and its Tait stiffness B (Pa)
        self.c_material = self._material_sound_speeds(sim)
        self.B = sim.rho0 * self.c_material**2 / options.gamma
        #: the fastest sound speed of the materials in the scene, m/s: time step, speed bound
        self.c_max = float(max(self.c_material[k] for k, m in enumerate(needs.materials)
                               if m.used))
        boundary = type(sim.boundary)
        self.wall_continuity = WALL_CONTINUITY in boundary.capabilities
        # the wall velocity through the declared name, or the walls' own velocity
        self._wall_velocity = WALL_VELOCITY if WALL_VELOCITY in boundary.provides else "vel"
        self._bodies = self.runs(BODIES)
        self._walls = self.runs(WALLS)
        self._strain = self.runs(STRAIN_RATE)
        if self._strain:
            sim.viscosity.use_gradient(options.strain_rate_gradient)
        #: walls whose mass follows their density (volume forms, extrapolated walls)
        self._fixed_wall_volumes = (self._walls and options.momentum_forms != "mass"
                                    and not self.wall_continuity and needs.multi_material)
        for name in self.fields(options, needs):
            shape = (2,) if name in ("acc", "vel_half", "pos_start", "vel_start", "dvel",
                                     "acc_bg") else (4,) if name == "kinv" else ()
            ps.add_field(name, shape)
        if self._fixed_wall_volumes:  # a field, so that it follows the particles' reordering
            walls = ps.indices(WALL)
            ps.vol_wall[walls] = ps.m[walls] / ps.rho[walls]
        self._forces = force_loop(sim.kernel, needs.viscous, options.artificial_viscosity > 0,
                                  options.delta > 0, self.wall_continuity,
                                  self.body_terms(options, needs),
                                  corrected=options.gradient_correction,
                                  normalised=options.viscous_normalisation and needs.viscous,
                                  artificial_walls=options.artificial_viscosity_walls)
        self._renormalise = (renormalisation_loop(sim.kernel) if self.runs(CORRECTION)
                             else None)
        self._kinv_dummy = np.zeros((1, 4))
        self._lnorm_dummy = np.ones(1)
        self._mu_dummy = np.zeros(1)
        self.eta2 = (options.viscous_eta * sim.h) ** 2
        self._shift = None
        self._shift_velocity = None
        if self.runs(SHIFTING):
            if options.shifting_velocity:
                self._shift_velocity = shift_loop(sim.kernel)
            else:
                self._shift = shift_gradient_loop(sim.kernel)
        self._transport = transport_loop(sim.kernel) if self.runs(TRANSPORT) else None
        #: background pressure of the transport velocity, Pa
        self.pb_transport = options.transport_velocity * float(np.max(sim.rho0)) * self.c0**2
        self.evaluations = 0

    def _material_sound_speeds(self, sim) -> np.ndarray:
        """c of each [[materials]] entry (m/s): c0 for all, or with ``phase_sound_speed =
        'equal_stiffness'`` c0 sqrt(rho_max / rho0), rho_max the largest reference density
        among the materials the scene uses, so that B = rho0 c^2 / gamma is one value."""
        rho0 = np.asarray(sim.rho0, dtype=float)
        if self.options.phase_sound_speed == "equal":
            return np.full(len(rho0), self.c0)
        used = [k for k, m in enumerate(sim.needs.materials) if m.used]
        return self.c0 * np.sqrt(float(rho0[used].max()) / rho0)

    def _check_sound_speed(self, sim) -> None:
        """Refuse a sound speed at or below the fastest fluid particle at the start (Mach >=
        1: the first state check would call it a blow-up, since the bound is c0)."""
        ps = sim.particles
        fluid = ps.kind == FLUID
        vmax = float(np.sqrt(np.max(np.einsum("ij,ij->i", ps.vel[fluid], ps.vel[fluid]),
                                    initial=0.0)))
        if self.c0 <= vmax:
            how = ("scheme.sound_speed" if self.options.sound_speed is not None else
                   "scheme.sound_speed_factor x the scene's velocity scale")
            raise ConfigError(
                f"{how} gives c0 = {self.c0:.4g} m/s, not above the fastest initial fluid "
                f"speed {vmax:.4g} m/s (Mach >= 1); wcsph needs c0 of about 10x the flow's "
                "speeds: raise scheme.sound_speed or scheme.sound_speed_factor")

    def _keep_wall_volumes(self) -> None:
        """With the volume forms and several materials: each wall particle keeps its lattice
        volume V = m / rho (m^2). The boundary gives a wall the material of its nearest fluid
        particle and the equation of state that material's density, while its mass was set
        with the first material's density: next to air over water a wall's m / rho would be
        1000 times its cell, and the volume forms weigh every neighbour by it."""
        if self._fixed_wall_volumes:
            ps = self.sim.particles
            rows = ps.indices(WALL)
            ps.m[rows] = ps.vol_wall[rows] * ps.rho[rows]

    # -- pieces ------------------------------------------------------------------------------
    def _eos(self) -> None:
        self.ran(EOS)
        ps = self.sim.particles
        tait_pressure_loop(ps.rho, ps.p, ps.material, ps.kind, self.sim.rho0, self.B,
                           self.options.gamma, self.options.background_pressure,
                           self.wall_continuity)

    def _evaluate(self) -> None:
        sim = self.sim
        ps = sim.particles
        self._eos()
        vwall = ps.vel
        if self._walls:
            self.ran(WALLS)
            sim.boundary.update()
            if not self.wall_continuity:
                tait_density_loop(ps.solids(), ps.rho, ps.p, ps.material, sim.rho0, self.B,
                                  self.options.gamma, self.options.background_pressure)
                self._keep_wall_volumes()
            vwall = ps.fields[self._wall_velocity]
        if self._strain:
            self.ran(STRAIN_RATE)
            sim.viscosity.update(vwall)
        nb = sim.neighbors
        kinv, lnorm = self._kinv_dummy, self._lnorm_dummy
        if self._renormalise is not None:
            self.ran(CORRECTION)
            self._renormalise(ps.pos, ps.rho, ps.m, ps.kind, nb.start, nb.index, sim.h, nb.px,
                              nb.py, self.eta2, ps.kinv, ps.lnorm)
            kinv, lnorm = ps.kinv, ps.lnorm
        self.ran(FORCES)
        mu = ps.mu if sim.needs.viscous else self._mu_dummy
        self._forces(ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu, ps.kind, ps.material,
                     nb.start, nb.index,
                     sim.h, nb.px, nb.py, self.eta2, self.options.artificial_viscosity, self.c0,
                     self.options.delta, sim.gravity[0], sim.gravity[1], ps.acc, ps.drho, kinv,
                     lnorm)
        if self._transport is not None:
            self.ran(TRANSPORT)
            self._transport(ps.pos, ps.vel, ps.dvel, ps.rho, ps.m, ps.kind, nb.start, nb.index,
                            sim.h, nb.px, nb.py, self.pb_transport, ps.acc, ps.drho, ps.acc_bg)
        if self._bodies:
            self.ran(BODIES)
            sim.body_stage.forces(vwall, self.eta2)
        self.evaluations += 1

    # -- Scheme API --------------------------------------------------------------------------
    def initialise(self) -> None:
        """Densities from the scene's initial (gauge) pressure, then the first forces; the
        background pressure is added on top by the equation of state. With the transport
        velocity the masses follow the densities (m = rho V, the scene's volumes V kept): the
        background-pressure push acts on the volumes m / rho, and a lattice of unequal
        volumes would be pushed about from the first step; ``initial_mass = 'density'`` does
        the same without it, for the wall and body particles too (at the density of the
        pressure the boundary gives them at the start). Then the boundary's own start
        (:meth:`Boundary.initialise`, e.g. dynamic walls' pressure from the fluid) and, for
        walls integrated by continuity, their density from the pressure it set."""
        sim = self.sim
        ps = sim.particles
        fluid = ps.indices(FLUID)
        before = ps.rho[fluid].copy()
        tait_density_loop(fluid, ps.rho, ps.p, ps.material, sim.rho0, self.B, self.options.gamma,
                          0.0)
        by_density = self.options.initial_mass == "density"
        if self._transport is not None or by_density:
            ps.m[fluid] *= ps.rho[fluid] / before
        if self._walls:
            solids = ps.solids()
            wall_before = ps.rho[solids].copy()
            sim.boundary.initialise()
            if by_density and not self.wall_continuity:
                sim.boundary.update()  # extrapolated walls: their pressure at the start
            if self.wall_continuity or by_density:
                tait_density_loop(solids, ps.rho, ps.p, ps.material, sim.rho0, self.B,
                                  self.options.gamma, 0.0)
            if by_density:  # wall volumes m / rho their lattice cells too
                ps.m[solids] *= ps.rho[solids] / wall_before
        self._evaluate()

    def time_step_limits(self) -> dict[str, float]:
        """The limits (s) the step is the smallest of (the base class's ``time_step``):
        acoustic CFL cfl h / (c0 + u_max), force force_factor sqrt(h / |a|_max) (|a| from
        the last force evaluation) and viscous viscous_factor h^2 / nu_max, the last with
        the physical viscosity only (as Monaghan's alpha enters no limit)."""
        sim = self.sim
        ps = sim.particles
        h = sim.h
        o = self.options
        vmax, amax = max_speed_and_acceleration(ps.vel, ps.acc, ps.kind)
        nu = sim.viscosity.max_kinematic() if sim.viscosity is not None else 0.0
        return finite({"acoustic CFL": acoustic_limit(o.cfl, h, self.c_max, vmax),
                       "force": acceleration_limit(o.force_factor, h, amax),
                       "viscous": viscous_limit(o.viscous_factor, h, nu)})

    def sound_speed(self) -> float:
        """The fastest material's sound speed (m/s): c0, or more with ``phase_sound_speed =
        'equal_stiffness'``."""
        return self.c_max

    def numerical_viscosity(self) -> float:
        """Monaghan's artificial viscosity as the kinematic viscosity it adds to a shear
        flow, alpha h c0 / 16 in 2D (:func:`sphkit.sph.stability.shear_viscosity`)."""
        return shear_viscosity(self.options.artificial_viscosity, self.sim.h, self.c0)

    def plan_notes(self) -> list[str]:
        o = self.options
        if o.sound_speed is not None:
            how = "scheme.sound_speed"
        else:
            how = (f"scheme.sound_speed_factor = {o.sound_speed_factor:g} x the scene's "
                   f"velocity scale {self.sim.setup.velocity_scale:.4g} m/s")
        notes = [f"sound speed c0 = {self.c0:.4g} m/s from {how}; Tait B = rho0 c0^2 / "
                 f"gamma, gamma = {o.gamma:g}"]
        if self.sim.needs.multi_material:
            per = ", ".join(f"{m.name} {self.c_material[k]:.4g} m/s"
                            for k, m in enumerate(self.sim.needs.materials) if m.used)
            notes.append(f"sound speed per material (phase_sound_speed = "
                         f"'{o.phase_sound_speed}'): {per}; pressure and viscous terms in "
                         f"the {o.momentum_forms} forms (momentum_forms)")
        return notes

    def plan_warnings(self) -> list[str]:
        """A sound speed derived from the scene's velocity scale (no scheme.sound_speed)
        that cannot cross the scene's length scale within run.end_time: zero or tiny
        gravity makes a gravity-driven scene's velocity scale, and so c0, vanish; the
        pressure cannot respond within the run and the blow-up bound, c0, is below any
        speed the flow may reach. An explicit scheme.sound_speed is the user's choice and
        is not warned about (short runs of a slow channel flow set one). And a cfl past
        :data:`MEASURED_STABLE_CFL` where the acoustic limit binds."""
        sim = self.sim
        out = []
        limits = self.time_step_limits()
        if (self.options.cfl > MEASURED_STABLE_CFL and limits
                and min(limits, key=limits.get) == "acoustic CFL"):
            out.append(f"scheme.cfl = {self.options.cfl:g} is past {MEASURED_STABLE_CFL}, the "
                       "largest value found clean on every case of docs/stability.md (first "
                       "flagged from 0.555 to 0.65): expect density-error or energy health "
                       "warnings")
        out += self._density_ratio_warnings()
        end = float(sim.config.run.end_time)
        L = float(sim.setup.length_scale)
        if self.options.sound_speed is not None or self.c0 * end >= L:
            return out
        how = (f"scheme.sound_speed_factor x the scene's velocity scale "
               f"{sim.setup.velocity_scale:.3g} m/s; gravity = {list(sim.config.gravity)} "
               "m/s^2, from which a gravity-driven scene takes its velocity scale")
        return out + [f"sound speed c0 = {self.c0:.3g} m/s (from {how}) takes L / c0 = "
                f"{L / self.c0:.3g} s to cross the scene's length scale L = {L:.3g} m, "
                f"longer than run.end_time = {end:g} s: the pressure cannot respond within "
                f"the run and the blow-up bound is {self.c0:.3g} m/s; set scheme.sound_speed "
                "(m/s) to about 10x the speeds the flow will reach"]

    def _density_ratio_warnings(self) -> list[str]:
        """Several densities with the mass forms (a spurious force at the interface: sand
        under water moves within 0.4 s), and a ratio above 10, at which no option set of
        docs/validation/two_fluids.md keeps a tank at rest (water under air: 0.75-0.84 s).
        Warnings, not errors: the landslides run sand under water with the mass forms."""
        sim = self.sim
        used = [k for k, m in enumerate(sim.needs.materials) if m.used]
        if len(used) < 2:
            return []
        rho0 = np.asarray(sim.rho0, dtype=float)[used]
        ratio = float(rho0.max() / rho0.min())
        out = []
        if self.options.momentum_forms == "mass" and ratio > 1.0:
            out.append(f"materials of density ratio {ratio:.3g} with scheme.momentum_forms = "
                       "'mass': the mass forms give a spurious force across a density jump "
                       "(a layer of sand under water at rest moves within 0.4 s); set "
                       "momentum_forms = 'volume' (docs/validation/two_fluids.md)")
        if ratio > 10.0:
            out.append(f"materials of density ratio {ratio:.3g}: wcsph has not kept such "
                       "layers at rest (water under air blew up at 0.75-0.84 s with "
                       "momentum_forms = 'weighted'; a water column collapsing in air ran, "
                       "docs/validation/two_fluids.md)")
        return out

    def step(self, dt: float) -> None:
        sim = self.sim
        if self._bodies:  # body velocity over this step, from the last force
            self.ran(BODIES)
            sim.body_stage.advance(sim.t, dt, sim.body_stage.last_force)
        self.ran(INTEGRATE)
        if self.options.integrator == "kdk":
            self._step_kdk(dt)
        else:
            self._step_symplectic(dt)
        if self._shift is not None or self._shift_velocity is not None:
            self.ran(SHIFTING)
            self._apply_shifting(dt)

    def _apply_shifting(self, dt: float) -> None:
        """dr = -A h |u| dt grad C (Lind et al. 2012), capped at 0.1 h per step; with
        ``shifting_velocity`` also u += (dr . grad) u (the loop of isph_three_step)."""
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        fluid = ps.indices(FLUID)
        if self._shift_velocity is not None:
            dr = np.empty((len(fluid), 2))
            du = np.empty((len(fluid), 2))
            self._shift_velocity(fluid, ps.pos, ps.vel, ps.rho, ps.m, nb.start, nb.index,
                                 sim.h, nb.px, nb.py, sim.dx, self.options.shifting, dt,
                                 math.inf, 0.1 * sim.h, dr, du)
            ps.pos[fluid] += dr
            ps.vel[fluid] += du
            nb.wrap(ps.pos)
            return
        grad = np.empty((len(fluid), 2))
        self._shift(fluid, ps.pos, ps.rho, ps.m, nb.start, nb.index, sim.h, nb.px, nb.py,
                    sim.dx, grad)
        speed = np.sqrt(np.einsum("ij,ij->i", ps.vel[fluid], ps.vel[fluid]))
        dr = -(self.options.shifting * sim.h * dt * speed)[:, None] * grad
        size = np.sqrt(np.einsum("ij,ij->i", dr, dr))
        cap = 0.1 * sim.h
        dr *= np.minimum(1.0, cap / np.maximum(size, 1e-300))[:, None]
        ps.pos[fluid] += dr
        nb.wrap(ps.pos)

    def _step_kdk(self, dt: float) -> None:
        sim = self.sim
        ps = sim.particles
        half = 0.5 * dt
        np.multiply(ps.acc, half, out=ps.vel_half)
        ps.vel_half += ps.vel
        np.multiply(ps.drho, half, out=ps.rho_half)
        ps.rho_half += ps.rho
        if self._transport is not None:  # u~ - u over the half step (Adami et al. 2013)
            np.multiply(ps.acc_bg, half, out=ps.dvel)
            ps.pos += dt * ps.dvel
        ps.pos += dt * ps.vel_half  # walls: vel = acc = 0, so they stay
        ps.vel += dt * ps.acc  # predicted v_{n+1} for the velocity-dependent terms
        ps.rho += dt * ps.drho
        sim.neighbors.wrap(ps.pos)
        self.ran(NEIGHBOURS)
        sim.neighbors.update(ps)
        self._evaluate()
        np.multiply(ps.acc, half, out=ps.vel)
        ps.vel += ps.vel_half
        np.multiply(ps.drho, half, out=ps.rho)
        ps.rho += ps.rho_half
        self._eos()

    def _step_symplectic(self, dt: float) -> None:
        sim = self.sim
        ps = sim.particles
        half = 0.5 * dt
        ps.pos_start[:] = ps.pos
        ps.vel_start[:] = ps.vel
        ps.rho_start[:] = ps.rho
        ps.pos += half * ps.vel
        ps.vel += half * ps.acc
        ps.rho += half * ps.drho
        sim.neighbors.wrap(ps.pos)
        self.ran(NEIGHBOURS)
        sim.neighbors.update(ps)
        self._evaluate()
        rho_half = ps.rho.copy()
        ps.vel[:] = ps.vel_start + dt * ps.acc
        eps = -(ps.drho / rho_half) * dt
        ps.rho[:] = ps.rho_start * (2.0 - eps) / (2.0 + eps)
        ps.pos += half * ps.vel
        sim.neighbors.wrap(ps.pos)
        self.ran(NEIGHBOURS)
        sim.neighbors.update(ps)
        self._evaluate()

    def elastic_energy(self) -> float:
        """Energy stored by the Tait equation in the fluid, J per m of width:
        sum m e(rho), e = B / rho_0 [(r^(gamma-1) - 1) / (gamma - 1) + 1/r - 1], r = rho / rho_0,
        the work int p / rho^2 drho of compressing from rho_0 (the background pressure, a
        constant, stores none). Used by the energy health check."""
        ps = self.sim.particles
        fluid = ps.indices(FLUID)
        mat = ps.material[fluid]
        rho0 = self.sim.rho0[mat]
        r = ps.rho[fluid] / rho0
        g = self.options.gamma
        e = self.B[mat] / rho0 * ((r ** (g - 1.0) - 1.0) / (g - 1.0) + 1.0 / r - 1.0)
        return float(np.dot(ps.m[fluid], e))

    @property
    def health_bounds(self) -> dict[str, tuple[str, float]]:
        """Default health bounds (sphkit.engine.health): the density error of a weakly-
        compressible fluid scales as Mach^2 = (U / c0)^2; the bound is 5 Mach^2, at least 3 %.
        With rigid bodies 20 Mach^2, at least 20 %: the fluid dragged behind a body's corner
        goes into tension for a few frames (Heinrich's slide: 16 % in 13 particles at
        t = 0.15 s, docs/health.md)."""
        mach = self.sim.setup.velocity_scale / self.c0
        if self.sim.needs.bodies:
            return {"density_error": ("warn", max(0.2, 20.0 * mach**2))}
        return {"density_error": ("warn", max(0.03, 5.0 * mach**2))}

    def diagnostics(self) -> dict[str, float]:
        ps = self.sim.particles
        fluid = ps.indices(FLUID)
        rho0 = self.sim.rho0[ps.material[fluid]]
        return {"density_error": float(np.max(np.abs(ps.rho[fluid] - rho0) / rho0)),
                "sound_speed": self.c0}

"""Health checks of a run: is a run that did not blow up still right?

Measured on every output frame (and, for the work of a driving body force, accumulated every
step), written to the output as per-frame variables ``health_<check>[_<material>]``, and
judged against a bound:

=================  ==========================================================================
check              value (dimensionless)
=================  ==========================================================================
``density_error``  max |rho - rho_0| / rho_0 over the fluid particles of each material
``energy``         (E - E_0 - W) / E_0: energy created beyond the initial total E_0 and the
                   work W of a body force along a periodic axis; E = kinetic + potential
                   (-m g . x) + the scheme's elastic energy. A dissipative system without
                   driving can only lose energy, so a positive value is an error of the run
``volume``         |V / V_0 - 1| per material, V = sum m / rho
``mass``           |M / M_0 - 1| per material, M = sum m
``ppe_residual``   the largest relative residual of the frame's pressure solves (a scheme
                   that reports ``ppe_residual_max`` in its diagnostics)
``free_surface``   share of the fluid flagged as free surface, in a domain whose fluid had
                   no free-surface particle at the start (a void opened inside)
``disorder``       share of the fluid particles with a neighbour closer than
                   ``DISORDER_DISTANCE`` x dx (pairing and clumping: a lattice spaced dx has
                   none; the tensile and pairing instabilities bring pairs together)
=================  ==========================================================================

A value above its bound is a warning (the run completes, its status names the check, when and
by how much) or an error (:class:`HealthError`, which ends the run like a blow-up). Defaults
come from :data:`DEFAULTS`, then the scheme's ``health_bounds`` (a class attribute or property:
``{check: (mode, bound)}``), then the config's ``[run.health]``. docs/health.md has the
measurements behind the defaults.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from sphkit.api.errors import ConfigError, InstabilityError
from sphkit.api.particles import FLUID
from sphkit.sph.jit import jit, prange

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation

MODES = ("off", "warn", "error")

#: check name -> (mode, bound) for a scheme that declares nothing
DEFAULTS: dict[str, tuple[str, float]] = {
    "density_error": ("warn", 0.05),
    "energy": ("warn", 0.05),
    "volume": ("warn", 0.05),
    "mass": ("warn", 1e-9),
    "ppe_residual": ("warn", 1e-2),
    "free_surface": ("warn", 0.01),
    "disorder": ("warn", 0.05),
}

#: a fluid particle is "paired" when a neighbour is closer than this many initial spacings
DISORDER_DISTANCE = 0.5

#: check name -> what its value is (for messages, long names and docs)
MEANING: dict[str, str] = {
    "density_error": "largest |rho - rho_0| / rho_0",
    "energy": "energy created beyond the initial total and the work input, over the "
              "initial total: (E - E_0 - W) / E_0",
    "volume": "volume change |V / V_0 - 1|, V = sum m / rho",
    "mass": "mass change |M / M_0 - 1|",
    "ppe_residual": "largest relative residual of the pressure Poisson solves since the last "
                    "frame",
    "free_surface": "share of the fluid flagged as free surface in a closed domain",
    "disorder": "share of the fluid particles with a neighbour closer than "
                f"{DISORDER_DISTANCE} dx",
}


@jit
def _fluid_power(m, vel, kind, gx, gy):
    """sum over fluid particles (kind 0) of m (gx u + gy v): one pass, no temporaries (it runs
    every step of a driven flow)."""
    total = 0.0
    for i in range(m.shape[0]):
        if kind[i] == 0:
            total += m[i] * (gx * vel[i, 0] + gy * vel[i, 1])
    return total


@jit(parallel=True)
def _paired(pos, kind, start, index, px, py, r2min):
    """Number of fluid rows (kind 0) with a fluid neighbour of the Verlet list closer than
    sqrt(r2min) (m); periodic axes by the shortest image (period px, py; 0: none). Wall
    rows are left out: fluid rests against the first wall row at about dx / 2."""
    n = pos.shape[0]
    flag = np.zeros(n, np.int64)
    for a in prange(n):
        if kind[a] != 0:
            continue
        for k in range(start[a], start[a + 1]):
            b = index[k]
            if kind[b] != 0 or b == a:
                continue
            dx = pos[a, 0] - pos[b, 0]
            dy = pos[a, 1] - pos[b, 1]
            if px > 0.0:
                dx -= px * np.rint(dx / px)
            if py > 0.0:
                dy -= py * np.rint(dy / py)
            if dx * dx + dy * dy < r2min:
                flag[a] = 1
                break
    return flag.sum()


class HealthError(InstabilityError):
    """A health check passed its error bound. ``check`` names it, ``value`` and ``bound`` are
    the measured value and the bound (the attributes of :class:`InstabilityError` too:
    ``step``, ``time``, ``particle`` (None) and ``quantity`` (the output variable))."""

    def __init__(self, message: str, *, step: int, time: float, check: str, variable: str,
                 value: float, bound: float) -> None:
        super().__init__(message, step=step, time=time, particle=None, quantity=variable)
        self.check = check
        self.value = value
        self.bound = bound


class HealthWarning(UserWarning):
    """A health check passed its warning bound; the run went on."""


@dataclass(frozen=True)
class Setting:
    """The resolved mode ("off", "warn", "error") and bound of one check."""

    mode: str
    bound: float


def resolve_settings(scheme: Any, config: Any) -> dict[str, Setting]:
    """Per check: :data:`DEFAULTS`, overridden by ``scheme.health_bounds``, overridden by the
    config's ``run.health`` (a :class:`sphkit.engine.config.HealthConfig` or None)."""
    out = {name: Setting(*DEFAULTS[name]) for name in DEFAULTS}
    declared = getattr(scheme, "health_bounds", None) or {}
    for name, (mode, bound) in dict(declared).items():
        if name not in out:
            raise ConfigError(f"scheme {getattr(scheme, 'name', scheme)!r} declares health "
                              f"bounds for an unknown check {name!r}; checks: "
                              f"{', '.join(DEFAULTS)}")
        out[name] = Setting(str(mode), float(bound))
    if config is not None:
        for name in DEFAULTS:
            item = getattr(config, name, None)
            if item is None:
                continue
            cur = out[name]
            out[name] = Setting(item.mode or cur.mode,
                                float(item.bound) if item.bound is not None else cur.bound)
    for name, s in out.items():
        if s.mode not in MODES or not (s.bound > 0 and math.isfinite(s.bound)):
            raise ConfigError(f"health check {name}: mode {s.mode!r} bound {s.bound!r}; the "
                              f"mode must be one of {', '.join(MODES)} and the bound a finite "
                              "number > 0")
    return out


@dataclass
class Finding:
    """A check's variable that passed its warning bound: when first, and its worst."""

    check: str
    variable: str
    bound: float
    first_time: float
    first_step: int
    worst: float
    worst_time: float
    frames: int = 1

    def describe(self) -> str:
        return (f"{self.variable} above {self.bound:.3g} from t = {self.first_time:.4g} s "
                f"(step {self.first_step}) in {self.frames} frame(s), worst "
                f"{self.worst:.3g} ({self.worst / self.bound:.3g}x the bound) at t = "
                f"{self.worst_time:.4g} s")


@dataclass(frozen=True)
class Variable:
    """One per-frame output variable of a check."""

    name: str
    check: str | None  # the check that judges it; None: recorded only
    units: str
    long_name: str


@dataclass
class HealthMonitor:
    """Measures and judges the health checks of one run.

    Build it after ``scheme.initialise()`` (the reference state is taken then); call
    :meth:`after_step` after every step with the step's dt (s) and :meth:`check_frame` on
    every frame with the scheme's frame diagnostics.
    """

    sim: Simulation
    config: Any = None
    settings: dict[str, Setting] = field(init=False)
    variables: list[Variable] = field(init=False, default_factory=list)
    findings: dict[str, Finding] = field(init=False, default_factory=dict)
    notes: list[str] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        sim = self.sim
        ps = sim.particles
        self.settings = resolve_settings(sim.scheme, self.config)
        self.names = tuple(sim.material_names)
        fluid = ps.indices(FLUID)
        present = np.unique(ps.material[fluid])
        self.materials = [(int(k), self.names[int(k)]) for k in present]
        self.single = len(self.names) == 1
        on = {n for n, s in self.settings.items() if s.mode != "off"}
        # -- density, volume, mass: per material
        for check, units in (("density_error", "1"), ("volume", "1"), ("mass", "1")):
            if check in on:
                for _, name in self.materials:
                    self._add(self._var(check, name), check, units,
                              f"{MEANING[check]} of material {name}")
        self.V0 = self._per_material(ps.m[fluid] / ps.rho[fluid], fluid)
        self.M0 = self._per_material(ps.m[fluid], fluid)
        # -- energy
        self.energy_on = "energy" in on and self._energy_applicable()
        if self.energy_on:
            self._energy_setup(fluid)
        # -- PPE residual: known once the first frame's diagnostics arrive
        self.ppe_on = "ppe_residual" in on and callable(getattr(sim.scheme, "diagnostics", None))
        self._ppe_var: Variable | None = None
        # -- free surface in a closed domain
        self.surface_on = False
        if "free_surface" in on and ps.has("free_surface"):
            if not np.any(ps.fields["free_surface"][fluid]):
                self.surface_on = True
                self._add("health_free_surface", "free_surface", "1", MEANING["free_surface"])
            else:
                self.notes.append("free_surface: not checked (the fluid has a free surface at "
                                  "the start)")
        # -- particle disorder
        self.disorder_on = "disorder" in on
        if self.disorder_on:
            self._add("health_disorder", "disorder", "1", MEANING["disorder"])

    # -- helpers ---------------------------------------------------------------------------
    def _var(self, check: str, material: str) -> str:
        return f"health_{check}" if self.single else f"health_{check}_{material}"

    def _add(self, name: str, check: str | None, units: str, long_name: str) -> None:
        self.variables.append(Variable(name, check, units, long_name))

    def _per_material(self, values: np.ndarray, rows: np.ndarray) -> np.ndarray:
        mat = self.sim.particles.material[rows]
        return np.bincount(mat, weights=values, minlength=len(self.names))

    # -- energy ----------------------------------------------------------------------------
    def _energy_applicable(self) -> bool:
        """False (with a note) where work enters that is not accounted: moving walls, walls
        with a prescribed wall velocity (a lid) or bodies. A body force along a periodic axis
        is accounted as work."""
        sim = self.sim
        ps = sim.particles
        solid = np.flatnonzero(ps.kind != FLUID)
        if sim.body_stage is not None or len(sim.config.bodies):
            self.notes.append("energy: not checked (bodies exchange work with the fluid)")
            return False
        if len(solid) and np.any(ps.vel[solid] != 0.0):
            self.notes.append("energy: not checked (moving walls do work on the fluid)")
            return False
        # a lid: walls that stay in place but show the fluid a velocity (Block.wall_velocity)
        if ps.has("wall_velocity") and np.any(ps.fields["wall_velocity"][solid] != 0.0):
            self.notes.append("energy: not checked (walls with a wall_velocity, such as a "
                              "lid, do work on the fluid)")
            return False
        return True

    def _energy_setup(self, fluid: np.ndarray) -> None:
        sim = self.sim
        g = np.asarray(sim.gravity, dtype=float)
        periodic = sim.needs.periodic
        # potential along non-periodic axes; the body force along a periodic axis drives
        self.g_pot = np.where(periodic, 0.0, g)
        self.g_drive = np.where(periodic, g, 0.0)
        self.driven = bool(np.any(self.g_drive != 0.0))
        ps = sim.particles
        height = -(ps.pos[fluid] @ self.g_pot)
        self.pe_ref = float(np.sum(ps.m[fluid]) * (height.min() if len(height) else 0.0))
        self.work = 0.0
        self._power = self._drive_power() if self.driven else 0.0
        parts = self.energy_parts()
        self.E0 = sum(parts.values())
        scale = self.E0
        if not scale > 0:
            scale = 0.5 * float(np.sum(ps.m[fluid])) * sim.setup.velocity_scale ** 2
        self.E_scale = scale
        if not self.E_scale > 0:
            self.energy_on = False
            self.notes.append("energy: not checked (no initial energy and no velocity scale)")
            return
        self._add("health_energy", "energy", "1", MEANING["energy"])
        for k, long in (("kinetic", "kinetic energy of the fluid, sum m |v|^2 / 2"),
                        ("potential", "potential energy of the fluid, -sum m g . x, above its "
                                      "lowest initial particle"),
                        ("elastic", "elastic energy stored by the scheme's equation of state"),
                        ("work", "work of the body force along periodic axes since t = 0")):
            self._add(f"energy_{k}", None, "J m-1", long)

    def _drive_power(self) -> float:
        """sum m g_drive . v over the fluid (W per m of width)."""
        ps = self.sim.particles
        return float(_fluid_power(ps.m, ps.vel, ps.kind, float(self.g_drive[0]),
                                  float(self.g_drive[1])))

    def energy_parts(self) -> dict[str, float]:
        """Kinetic, potential (above the initial lowest fluid particle) and elastic energy
        of the fluid, J per m of width."""
        sim = self.sim
        ps = sim.particles
        fluid = ps.indices(FLUID)
        m = ps.m[fluid]
        v = ps.vel[fluid]
        kinetic = 0.5 * float(np.dot(m, np.einsum("ij,ij->i", v, v)))
        potential = float(np.dot(m, -(ps.pos[fluid] @ self.g_pot))) - self.pe_ref
        elastic_fn = getattr(sim.scheme, "elastic_energy", None)
        elastic = float(elastic_fn()) if callable(elastic_fn) else 0.0
        return {"kinetic": kinetic, "potential": potential, "elastic": elastic}

    # -- per step and per frame ------------------------------------------------------------
    @property
    def needs_steps(self) -> bool:
        """Whether :meth:`after_step` does anything (the work of a driving body force)."""
        return self.energy_on and self.driven

    def after_step(self, dt: float) -> None:
        """Accumulate the work of the driving body force over the step just taken (s),
        trapezoidal in the fluid's power sum m g_drive . v."""
        if not (self.energy_on and self.driven):
            return
        p1 = self._drive_power()
        self.work += 0.5 * dt * (self._power + p1)
        self._power = p1

    def measure(self, diagnostics: dict[str, float]) -> dict[str, float]:
        """Every active check's values for the current state (see the module docstring)."""
        sim = self.sim
        ps = sim.particles
        out: dict[str, float] = {}
        fluid = ps.indices(FLUID)
        on = {n for n, s in self.settings.items() if s.mode != "off"}
        if "density_error" in on:
            rows, err = self._density_errors(fluid)
            mat = ps.material[rows]
            for k, name in self.materials:
                sel = err[mat == k]
                out[self._var("density_error", name)] = float(sel.max()) if len(sel) else 0.0
        if "volume" in on:
            vol = self._per_material(ps.m[fluid] / ps.rho[fluid], fluid)
            for k, name in self.materials:
                out[self._var("volume", name)] = abs(vol[k] / self.V0[k] - 1.0)
        if "mass" in on:
            mass = self._per_material(ps.m[fluid], fluid)
            for k, name in self.materials:
                out[self._var("mass", name)] = abs(mass[k] / self.M0[k] - 1.0)
        if self.energy_on:
            parts = self.energy_parts()
            total = sum(parts.values())
            out["health_energy"] = (total - self.E0 - self.work) / self.E_scale
            for k, v in parts.items():
                out[f"energy_{k}"] = v
            out["energy_work"] = self.work
        if self.ppe_on:
            res = diagnostics.get("ppe_residual_max")
            if res is not None:
                if self._ppe_var is None:
                    self._ppe_var = Variable("health_ppe_residual", "ppe_residual", "1",
                                             MEANING["ppe_residual"])
                    self.variables.append(self._ppe_var)
                out["health_ppe_residual"] = float(res)
        if self.surface_on:
            flags = ps.fields["free_surface"][fluid]
            out["health_free_surface"] = float(np.count_nonzero(flags)) / max(len(fluid), 1)
        if self.disorder_on:
            nb = sim.neighbors
            r2 = (DISORDER_DISTANCE * sim.dx) ** 2
            paired = _paired(ps.pos, ps.kind, nb.start, nb.index, float(nb.px), float(nb.py),
                             r2)
            out["health_disorder"] = float(paired) / max(len(fluid), 1)
        return out

    def _density_errors(self, fluid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fluid rows and their relative density error: the scheme's
        ``relative_density_errors()`` if it has one, else |rho - rho_0| / rho_0."""
        fn = getattr(self.sim.scheme, "relative_density_errors", None)
        if callable(fn):
            rows, err = fn()
            return np.asarray(rows), np.asarray(err, dtype=float)
        ps = self.sim.particles
        rho0 = self.sim.rho0[ps.material[fluid]]
        return fluid, np.abs(ps.rho[fluid] - rho0) / rho0

    def judge(self, values: dict[str, float]) -> None:
        """Compare each judged value with its bound: record a warning, or raise
        :class:`HealthError` for a check in error mode. NaN passes every bound: non-finite
        states are the blow-up check's."""
        sim = self.sim
        by_name = {v.name: v for v in self.variables}
        for name, value in values.items():
            var = by_name.get(name)
            if var is None or var.check is None:
                continue
            s = self.settings[var.check]
            if not value > s.bound:
                continue
            if s.mode == "error":
                raise HealthError(
                    f"health check {var.check} failed at step {sim.step}, t = {sim.t:.6g} s: "
                    f"{name} = {value:.4g} is above the error bound {s.bound:.4g} "
                    f"({MEANING[var.check]}; run.health.{var.check} sets the mode and bound)",
                    step=sim.step, time=sim.t, check=var.check, variable=name, value=value,
                    bound=s.bound)
            f = self.findings.get(name)
            if f is None:
                self.findings[name] = Finding(var.check, name, s.bound, sim.t, sim.step,
                                              value, sim.t)
            else:
                f.frames += 1
                if value > f.worst:
                    f.worst, f.worst_time = value, sim.t

    def check_frame(self, diagnostics: dict[str, float]) -> dict[str, float]:
        """Measure and judge; returns the values (for the output)."""
        values = self.measure(diagnostics)
        self.judge(values)
        return values

    def summary(self) -> str:
        """'' if no warning bound was passed, else one clause per variable that passed."""
        return "; ".join(f.describe() for f in self.findings.values())

    def warn(self) -> None:
        """Issue one :class:`HealthWarning` with :meth:`summary` if any bound was passed."""
        text = self.summary()
        if text:
            warnings.warn(f"health checks of the run: {text}", HealthWarning, stacklevel=3)

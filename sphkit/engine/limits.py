"""Stated limits and resource guards: what a run will cost and where it stops being sound.

:func:`assess` reads an assembled simulation at its current state (``sphkit plan`` calls it
after the scheme's ``initialise``, so its time-step limits are those of the first step): the
scheme's time-step limits (:meth:`~sphkit.api.plugins.Scheme.time_step_limits`) and the one
that binds, its sound speed and the Mach number, the blow-up speed bound, the numerical
viscosity of its stabilisation against the physical one, every setting of the schedule,
and estimates of the number of steps, frames, probe samples and output bytes.

:func:`guard` is the runner's one call before anything is written: a run whose first time
step is below :data:`~sphkit.api.plugins.DT_FLOOR_FRACTION` x ``run.end_time``, whose step
estimate exceeds ``run.limits.max_steps_estimate`` or whose output estimate exceeds
``run.limits.max_output_gb`` is refused with a :class:`~sphkit.api.errors.ConfigError`
naming the setting that causes it; the scheme's warnings about its settings (e.g. a sound
speed that collapsed with gravity) are issued as RuntimeWarnings. The guard reads the state
before the scheme's first force evaluation, so a limit set by the initial acceleration
(wcsph's force limit) is not in its estimate; the plan's figures include it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from sphkit.api.errors import ConfigError
from sphkit.api.particles import FLUID
from sphkit.api.plugins import DT_FLOOR_FRACTION
from sphkit.api.state import Simulation
from sphkit.engine.output import FRAME_VARS

#: the plan warns when the scheme's numerical viscosity exceeds this share of the smallest
#: physical one at the start: the effective Reynolds number is then more than 9 % below the
#: physical one (Re_eff / Re = 1 / (1 + ratio))
NUMERICAL_VISCOSITY_RATIO = 0.1
BYTES_PER_VALUE = 8  # float64


@dataclass
class Assessment:
    """The limits and costs of a run at the state it was assessed in (SI units)."""

    scheme: str
    #: the scheme's time-step limits, s, by name ({}: the scheme declares none)
    limits: dict[str, float]
    #: the step the run takes from here (s) and what sets it
    dt: float
    dt_source: str
    end_time: float
    sound_speed: float | None
    velocity_scale: float
    length_scale: float
    max_speed: float  # fastest fluid particle now, m/s
    speed_bound: float
    speed_bound_source: str
    #: smallest mu / rho_0 over fluid particles now, m^2/s (None: inviscid), and the largest
    nu_physical: float | None
    nu_physical_max: float
    nu_numerical: float
    frames: float
    probe_samples: float
    steps: float
    output_bytes: float
    frame_bytes: float
    probe_bytes: float
    #: the restart state of every frame (run.restart = "frames"; sphkit run --continue)
    restart_bytes: float = 0.0
    schedule: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: warnings a run issues too (the scheme's, a fixed dt past the limits)
    run_warnings: list[str] = field(default_factory=list)
    #: warnings only the plan states (the numerical viscosity)
    plan_warnings: list[str] = field(default_factory=list)

    @property
    def binding(self) -> str:
        """The name of the smallest time-step limit ('' if none is declared)."""
        return min(self.limits, key=self.limits.__getitem__) if self.limits else ""

    @property
    def mach(self) -> float | None:
        """The scene's velocity scale over the sound speed (None without a sound speed)."""
        if not self.sound_speed:
            return None
        return self.velocity_scale / self.sound_speed

    def reynolds(self, nu: float) -> float:
        """U L / nu with the scene's velocity and length scales (inf for nu = 0)."""
        return self.velocity_scale * self.length_scale / nu if nu > 0 else math.inf

    def lines(self) -> list[str]:
        """The plan's section on limits and costs."""
        out = ["time step (at the start):"]
        if self.limits:
            for name, dt in self.limits.items():
                mark = "  <- binds" if name == self.binding else ""
                out.append(f"  {name}: {dt:.4g} s{mark}")
        else:
            out.append(f"  limits not declared by scheme {self.scheme!r} "
                       "(Scheme.time_step_limits)")
        out.append(f"  first step: dt = {self.dt:.4g} s ({self.dt_source})")
        if self.sound_speed is not None:
            out.append(f"sound speed c0 = {self.sound_speed:.4g} m/s, Mach = U / c0 = "
                       f"{self.mach:.3g} (U = the scene's velocity scale "
                       f"{self.velocity_scale:.4g} m/s; fastest particle now "
                       f"{self.max_speed:.4g} m/s)")
        else:
            out.append(f"sound speed: none (scheme {self.scheme!r} declares none); the "
                       f"scene's velocity scale U = {self.velocity_scale:.4g} m/s")
        out.append(f"speed bound (blow-up): {self.speed_bound:.4g} m/s "
                   f"({self.speed_bound_source})")
        out.append("viscosity: " + self._viscosity_line())
        if self.notes:
            out.append("scheme settings:")
            out += [f"  {n}" for n in self.notes]
        out.append("schedule:")
        out += [f"  {s}" for s in self.schedule]
        out.append(f"estimates: {self.steps:.4g} steps (end_time / first dt, plus one per "
                   f"frame), {self.frames:.4g} frames, {self.probe_samples:.4g} probe "
                   f"samples, output {_size(self.output_bytes)} (frames "
                   f"{_size(self.frame_bytes)}, probes {_size(self.probe_bytes)}, restart state "
                   f"{_size(self.restart_bytes)})")
        for w in self.run_warnings + self.plan_warnings:
            out.append(f"warning: {w}")
        return out

    def _viscosity_line(self) -> str:
        if self.nu_physical is None:
            phys = "physical: inviscid"
        else:
            phys = (f"physical nu = {self.nu_physical:.4g} m^2/s (smallest at the start), "
                    f"Re = U L / nu = {self.reynolds(self.nu_physical):.4g}")
        if self.nu_numerical <= 0:
            return phys + "; numerical (the scheme's stabilisation): none declared"
        num = (f"numerical nu_art = {self.nu_numerical:.4g} m^2/s, Re = "
               f"{self.reynolds(self.nu_numerical):.4g}")
        if self.nu_physical is not None:
            eff = self.reynolds(self.nu_physical + self.nu_numerical)
            num += f"; together Re = {eff:.4g}"
        return f"{phys}; {num} (L = {self.length_scale:.4g} m)"


def _size(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def _ceil(x: float) -> float:
    """ceil as a float, inf for inf (math.ceil refuses it)."""
    return float(math.ceil(x)) if math.isfinite(x) else math.inf


def _count(end: float, interval: float) -> float:
    """Samples at 0, interval, 2 interval ... up to end (the runner's frames land on end)."""
    return _ceil(end / interval - 1e-9) + 1.0


def _scheme_dt(sim: Simulation) -> tuple[dict[str, float], float, str]:
    scheme = sim.scheme
    limits = dict(scheme.time_step_limits())
    if limits:
        name = min(limits, key=limits.__getitem__)
        dt, source = limits[name], f"the {name} limit of {scheme.name}"
    else:
        dt, source = float(scheme.time_step()), f"{scheme.name}'s time_step()"
    return limits, dt, source


def assess(sim: Simulation) -> Assessment:
    """The limits and costs of ``sim`` from its current state (see the module docstring)."""
    cfg = sim.config
    run = cfg.run
    scheme = sim.scheme
    ps = sim.particles
    limits, dt, source = _scheme_dt(sim)
    run_warnings = list(scheme.plan_warnings())
    if run.dt is not None:
        if limits and run.dt > min(limits.values()):
            name = min(limits, key=limits.__getitem__)
            run_warnings.append(
                f"run.dt = {run.dt:g} s is above the scheme's {name} limit "
                f"{limits[name]:.4g} s at the start: the fixed step is past the stated "
                "stability limit")
        dt, source = float(run.dt), "fixed by run.dt"
    fluid = ps.kind == FLUID
    vel = ps.vel[fluid]
    vmax = float(np.sqrt(np.max(np.einsum("ij,ij->i", vel, vel), initial=0.0)))
    nu_min: float | None = None
    nu_max = 0.0
    if sim.viscosity is not None and fluid.any():
        nu = ps.mu[fluid] / sim.rho0[ps.material[fluid]]
        nu_min, nu_max = float(nu.min()), float(nu.max())
    nu_num = float(scheme.numerical_viscosity())
    end = float(run.end_time)
    frames = _count(end, run.output_interval)
    probe_dt = run.probe_interval or run.output_interval
    samples = _count(end, probe_dt)
    steps = _ceil(end / dt) + frames - 1.0 if dt > 0 else math.inf
    if run.max_steps is not None:
        steps = min(steps, float(run.max_steps))
        frames = min(frames, float(run.max_steps) + 1.0)
    n = len(ps)
    fields = sum(1 for f, *_ in FRAME_VARS.values() if ps.has(f))
    # uncompressed: an upper bound of what zlib writes (run.output_compression)
    per_value = 4 if run.output_precision == "float32" else BYTES_PER_VALUE
    frame_bytes = frames * (fields * n * per_value + BYTES_PER_VALUE)
    values = sum(1 if pr.points is None else len(pr.points) for pr in sim.setup.probes)
    probe_bytes = samples * (values + 1) * BYTES_PER_VALUE
    # the restart state: every particle field in memory, the neighbour list's reference
    # positions and one more value a particle for the scheme's own (ISPH's pressure guess),
    # in float64 before the archive's compression
    state_values = sum(v.size for v in ps.fields.values()) + 3 * n
    restart_bytes = frames * state_values * BYTES_PER_VALUE if run.restart == "frames" else 0.0
    if run.max_speed is not None:
        bound, bound_source = float(run.max_speed), "run.max_speed"
    else:
        bound, bound_source = float(scheme.speed_limit()), f"{scheme.name}'s speed_limit()"
    schedule = [
        f"run.end_time = {end:g} s, run.output_interval = {run.output_interval:g} s "
        f"(a frame every interval; only the step crossing a frame time is shortened to "
        "land on it)",
        f"run.probe_interval = {probe_dt:g} s" + (
            "" if run.probe_interval else " (= output_interval)")
        + " (samples interpolated between steps: no step is shortened)",
        "run.dt = " + (f"{run.dt:g} s (fixed: the scheme's limits are not applied)"
                       if run.dt is not None else "adaptive (the scheme's limits)"),
        "run.max_steps = " + (f"{run.max_steps}" if run.max_steps is not None else "none"),
        f"run.limits: max_output_gb = {run.limits.max_output_gb:g}, max_steps_estimate = "
        f"{run.limits.max_steps_estimate:g}; time step floor {DT_FLOOR_FRACTION:g} x "
        "end_time",
    ]
    a = Assessment(
        scheme=scheme.name, limits=limits, dt=dt, dt_source=source, end_time=end,
        sound_speed=scheme.sound_speed(), velocity_scale=float(sim.setup.velocity_scale),
        length_scale=float(sim.setup.length_scale), max_speed=vmax, speed_bound=bound,
        speed_bound_source=bound_source, nu_physical=nu_min, nu_physical_max=nu_max,
        nu_numerical=nu_num, frames=frames, probe_samples=samples, steps=steps,
        output_bytes=frame_bytes + probe_bytes + restart_bytes, frame_bytes=frame_bytes,
        probe_bytes=probe_bytes, restart_bytes=restart_bytes, schedule=schedule,
        notes=list(scheme.plan_notes()),
        run_warnings=run_warnings)
    # nu_min = 0: no finite physical Re to compare with (e.g. the run's guard, which reads
    # mu before the first viscosity update; tests/test_examples.py runs the landslide so)
    if nu_num > 0 and nu_min and nu_num > NUMERICAL_VISCOSITY_RATIO * nu_min:
        a.plan_warnings.append(
            f"physical Re = {a.reynolds(nu_min):.4g}, numerical Re = {a.reynolds(nu_num):.4g}"
            f": the physical viscosity is not resolved (the numerical viscosity "
            f"{nu_num:.3g} m^2/s of {scheme.name}'s stabilisation is "
            f"{nu_num / nu_min:.3g} x the physical {nu_min:.3g} m^2/s, above "
            f"{NUMERICAL_VISCOSITY_RATIO:g})")
    return a


def check(a: Assessment, sim: Simulation) -> None:
    """Refuse (ConfigError) a run whose time would not advance or whose estimated steps or
    output pass ``[run.limits]``, naming the setting that causes it."""
    run = sim.config.run
    lim = run.limits
    why = ""
    if a.binding == "viscous" and run.dt is None:
        why = (f"; the largest kinematic viscosity mu / rho at the start is "
               f"{a.nu_physical_max:.4g} m^2/s (the materials' viscosity over their density)")
    if not (a.dt > 0 and math.isfinite(a.dt)):
        raise ConfigError(
            f"the first time step is dt = {a.dt!r} s ({a.dt_source}{why}): time would not "
            "advance (a gravity or force so large that sqrt(h / |a|) underflows, or a zero "
            "sound speed). Allowed: a finite first step > 0")
    if a.steps > lim.max_steps_estimate:
        by_frames = a.frames - 1.0 > a.end_time / a.dt
        if by_frames:
            cause = (f"run.output_interval = {run.output_interval:g} s gives {a.frames:.4g} "
                     "frames, and each can shorten a step")
        elif run.dt is not None:
            cause = f"run.end_time = {a.end_time:g} s at run.dt = {run.dt:g} s"
        else:
            cause = (f"run.end_time = {a.end_time:g} s at the first time step "
                     f"{a.dt:.4g} s ({a.dt_source}{why})")
        raise ConfigError(
            f"{cause}: an estimated {a.steps:.4g} steps, more than run.limits."
            f"max_steps_estimate = {lim.max_steps_estimate:g}. Shorten run.end_time, set "
            "run.max_steps to stop earlier, or raise run.limits.max_steps_estimate")
    floor = DT_FLOOR_FRACTION * a.end_time
    if not a.dt >= floor:  # with run.max_steps, or a raised max_steps_estimate
        raise ConfigError(
            f"the first time step is dt = {a.dt:.4g} s ({a.dt_source}{why}), below the floor "
            f"{DT_FLOOR_FRACTION:g} x run.end_time = {floor:.4g} s: time would not advance. "
            "Allowed: a first step of at least that")
    if a.output_bytes > lim.max_output_gb * 1e9:
        if a.frame_bytes >= a.probe_bytes:
            cause = (f"run.output_interval = {run.output_interval:g} s gives {a.frames:.4g} "
                     f"frames of {len(sim.particles)} particles ({_size(a.frame_bytes)})")
        else:
            probe_dt = run.probe_interval or run.output_interval
            cause = (f"run.probe_interval = {probe_dt:g} s gives {a.probe_samples:.4g} probe "
                     f"samples ({_size(a.probe_bytes)})")
        raise ConfigError(
            f"{cause}: an estimated output of {_size(a.output_bytes)}, more than run.limits."
            f"max_output_gb = {lim.max_output_gb:g} GB. Lengthen the interval, shorten "
            "run.end_time, or raise run.limits.max_output_gb")


def guard(sim: Simulation) -> Assessment:
    """The runner's check before a run writes anything: :func:`check` on :func:`assess` of
    the current state, then the run's warnings as RuntimeWarnings."""
    a = assess(sim)
    check(a, sim)
    for w in a.run_warnings:
        warnings.warn(f"{sim.scheme.name}: {w}", RuntimeWarning, stacklevel=2)
    return a

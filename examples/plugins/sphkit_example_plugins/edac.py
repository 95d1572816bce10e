"""Entropically damped artificial compressibility (EDAC), Ramachandran & Puri (2019).

The pressure is a field of its own, evolved instead of read from an equation of state:

    dp/dt = -rho c0^2 div u + nu_e lap p,   nu_e = alpha_e c0 h / 8,
    du/dt = -grad p / rho + (1/rho) div tau + g,

with the continuity equation for rho. The pressure diffusion damps the acoustic noise that a
Tait equation of state leaves in weakly-compressible SPH. Every pair formula comes from
:mod:`sphkit.sph.terms`: continuity, the symmetric pressure gradient, the Shao-Lo viscous
term, and the Shao-Lo Laplacian, which here diffuses pressure instead of solving a Poisson
equation. Integrated by kick-drift-kick; walls take the boundary plugin's pressure.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pydantic import Field

from sphkit.api import FLUID, Needs, Options, Requirement, Scheme, Stage
from sphkit.api.plugins import WALL_EXTRAPOLATED
from sphkit.sph import terms
from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops


@functools.cache
def edac_rates(kernel, viscous):
    """Pair loop writing du/dt (m/s^2), drho/dt (kg/m^3/s) and dp/dt (Pa/s) of fluid rows."""
    dwdr, support = kernel_ops(kernel).dwdr, kernel_ops(kernel).support
    pair, cont = terms.pair_geometry, terms.continuity
    press, visc, lap = terms.pressure_symmetric, terms.viscous_mass, terms.laplacian_mass

    @jit(parallel=True)
    def rates(pos, vel, vwall, rho, p, m, mu, kind, start, index, h, px, py, eta2, c0, nu_e,
              gx, gy, acc, drho, dp):
        rc2 = (support * h) ** 2
        for a in prange(pos.shape[0]):
            acc[a, 0], acc[a, 1], drho[a], dp[a] = 0.0, 0.0, 0.0, 0.0
            if kind[a] != 0:
                continue
            ax, ay, div, lp = gx, gy, 0.0, 0.0
            for k in range(start[a], start[a + 1]):
                b = index[k]
                dx, dy, r2 = pair(pos, a, b, px, py)
                if r2 >= rc2 or r2 == 0.0:
                    continue
                fr = dwdr(math.sqrt(r2), h) / math.sqrt(r2)
                div += cont(m[b] / rho[b], vel[a, 0] - vel[b, 0], vel[a, 1] - vel[b, 1],
                            fr * dx, fr * dy)
                lp += lap(m[b], rho[a], rho[b], fr * r2, r2, eta2) * (p[b] - p[a])
                c = press(m[b], rho[a], rho[b], p[a], p[b])
                ax -= c * fr * dx
                ay -= c * fr * dy
                if viscous:
                    wall = kind[b] != 0
                    ub = vwall[b] if wall else vel[b]
                    kv = visc(m[b], rho[a], rho[b], mu[a], mu[a] if wall else mu[b], fr * r2,
                              r2, eta2)
                    ax += kv * (vel[a, 0] - ub[0])
                    ay += kv * (vel[a, 1] - ub[1])
            acc[a, 0], acc[a, 1] = ax, ay
            drho[a] = rho[a] * div
            dp[a] = rho[a] * (c0 * c0 * div + nu_e * lp)

    return rates


class EDACOptions(Options):
    sound_speed_factor: float = Field(10.0, ge=1.0, description="c0 / the scene's speed scale")
    alpha_e: float = Field(0.5, ge=0.0, le=2.0, description="pressure damping, nu_e = "
                           "alpha_e c0 h / 8")
    cfl: float = Field(0.25, gt=0.0, le=0.5, description="dt <= cfl h / (c0 + u_max)")


class EDAC(Scheme):
    """EDAC with the shared SPH terms; walls and bodies via the boundary plugin's pressure."""

    name = "edac"
    description = "entropically damped artificial compressibility (EDAC)"
    citation = "Ramachandran & Puri (2019), Comput. Fluids 179:579-594"
    Options = EDACOptions

    @classmethod
    def stages(cls, options: EDACOptions, needs: Needs) -> list[Stage]:
        forces = ("continuity", "edac_pressure", "pressure_gradient", "gravity")
        return [Stage("neighbour list", ("verlet_list",)),
                *([Stage("wall update", ("boundary plugin",))] if needs.walls else []),
                *([Stage("strain rate and viscosity", ("velocity_gradient", "rheology"))]
                  if needs.strain_rate else []),
                Stage("forces", forces + (("viscous_shao_lo",) if needs.viscous else ())),
                Stage("integrate", ("kdk",))]

    @classmethod
    def requires(cls, options: EDACOptions, needs: Needs) -> tuple[Requirement, ...]:
        """Walls need their pressure from the boundary; their viscous velocity if it has one."""
        return (Requirement("boundary", capability=(WALL_EXTRAPOLATED,),
                            purpose="wall pressure extrapolated from the fluid"),
                Requirement("boundary", field="vel_wall", optional=True, fallback="vel",
                            purpose="the velocity walls show the viscous term"),
                ) if needs.walls else ()

    @classmethod
    def fields(cls, options: EDACOptions, needs: Needs) -> tuple[str, ...]:
        return ("acc", "drho", "dp", "vel_half", "rho_half", "p_half")

    def __init__(self, options: EDACOptions, sim) -> None:
        super().__init__(options, sim)
        for name in self.fields(options, sim.needs):
            sim.particles.add_field(name, (2,) if name in ("acc", "vel_half") else ())
        self.c0 = options.sound_speed_factor * sim.setup.velocity_scale
        self.nu_e = options.alpha_e * self.c0 * sim.h / 8.0
        self._rates = edac_rates(sim.kernel, sim.needs.viscous)
        # the wall velocity through the name the boundary declares, else the walls' own
        self._vwall = "vel_wall" if "vel_wall" in type(sim.boundary).provides else "vel"

    def _evaluate(self) -> None:
        sim, ps, nb = self.sim, self.sim.particles, self.sim.neighbors
        if sim.needs.walls:
            sim.boundary.update()
        vwall = ps.fields[self._vwall] if sim.needs.walls else ps.vel
        if sim.viscosity is not None:
            sim.viscosity.update(vwall)
        mu = ps.mu if sim.needs.viscous else np.zeros(1)
        self._rates(ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu, ps.kind, nb.start, nb.index,
                    sim.h, nb.px, nb.py, (0.1 * sim.h) ** 2, self.c0, self.nu_e,
                    sim.gravity[0], sim.gravity[1], ps.acc, ps.drho, ps.dp)

    def initialise(self) -> None:
        self._evaluate()

    def time_step(self) -> float:
        ps = self.sim.particles
        vmax = float(np.sqrt((ps.vel[ps.kind == FLUID] ** 2).sum(axis=1).max()))
        dt = self.options.cfl * self.sim.h / (self.c0 + vmax)
        if self.sim.viscosity is not None and self.sim.viscosity.max_kinematic() > 0:
            dt = min(dt, 0.125 * self.sim.h**2 / self.sim.viscosity.max_kinematic())
        return dt

    def step(self, dt: float) -> None:
        ps, half = self.sim.particles, 0.5 * dt
        ps.vel_half[:] = ps.vel + half * ps.acc
        ps.rho_half[:] = ps.rho + half * ps.drho
        ps.p_half[:] = ps.p + half * ps.dp
        ps.pos += dt * ps.vel_half
        ps.vel += dt * ps.acc
        ps.rho += dt * ps.drho
        ps.p += dt * ps.dp
        self.sim.neighbors.wrap(ps.pos)
        self.sim.neighbors.update(ps)
        self._evaluate()
        ps.vel[:] = ps.vel_half + half * ps.acc
        ps.rho[:] = ps.rho_half + half * ps.drho
        ps.p[:] = ps.p_half + half * ps.dp

    def speed_limit(self) -> float:
        return self.c0

"""Entropically damped artificial compressibility (EDAC), Ramachandran & Puri (2019).

The pressure is a field of its own, evolved instead of read from an equation of state:

    dp/dt = -rho c0^2 div u + nu_e lap p,   nu_e = alpha_e c0 h / 8,
    du/dt = -grad p / rho + (1/rho) div tau + g,

with the continuity equation for rho. The pressure diffusion damps the acoustic noise that a
Tait equation of state leaves in weakly-compressible SPH. Every pair formula comes from
:mod:`sphkit.sph.terms`: continuity, the symmetric pressure gradient, the Shao-Lo viscous
term, and the Shao-Lo Laplacian, which here diffuses pressure instead of solving a Poisson
equation. Integrated by the shared kick-drift-kick; walls take the boundary plugin's
pressure.
"""

from __future__ import annotations

import functools

from pydantic import Field

from sphkit.api import WALL_EXTRAPOLATED, Needs, Options, Scheme, explicit_stages, wall_requirements
from sphkit.sph import stability, terms
from sphkit.sph.integrate import KickDriftKick
from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops


@functools.cache
def edac_rates(kernel, viscous):
    """Pair loop writing du/dt (m/s^2), drho/dt (kg/m^3/s) and dp/dt (Pa/s) of fluid rows."""
    pair, cont, press = kernel_ops(kernel).pair, terms.continuity, terms.pressure_symmetric
    visc, lap = terms.viscous_mass, terms.laplacian_mass

    @jit(parallel=True)
    def rates(pos, vel, vwall, rho, p, m, mu, kind, start, index, h, px, py, eta2, c0, nu_e,
              gx, gy, acc, drho, dp):
        for a in prange(pos.shape[0]):
            acc[a, 0], acc[a, 1], drho[a], dp[a] = 0.0, 0.0, 0.0, 0.0
            if kind[a] != 0:
                continue
            ax, ay, div, lp = gx, gy, 0.0, 0.0
            for k in range(start[a], start[a + 1]):
                b = index[k]
                dx, dy, r2, fr = pair(pos, a, b, px, py, h)
                if fr == 0.0:
                    continue
                div += cont(m[b] / rho[b], vel[a, 0] - vel[b, 0], vel[a, 1] - vel[b, 1],
                            fr * dx, fr * dy)
                lp += lap(m[b], rho[a], rho[b], fr * r2, r2, eta2) * (p[b] - p[a])
                c = press(m[b], rho[a], rho[b], p[a], p[b])
                ax, ay = ax - c * fr * dx, ay - c * fr * dy
                if viscous:  # walls show the boundary's velocity and the fluid's viscosity
                    wall = kind[b] != 0
                    ub = vwall[b] if wall else vel[b]
                    kv = visc(m[b], rho[a], rho[b], mu[a], mu[a] if wall else mu[b], fr * r2,
                              r2, eta2)
                    ax, ay = ax + kv * (vel[a, 0] - ub[0]), ay + kv * (vel[a, 1] - ub[1])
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
    allocates = {"acc": (2,), "drho": (), "dp": ()}
    INTEGRATED = (("vel", "acc"), ("rho", "drho"), ("p", "dp"))

    @classmethod
    def stages(cls, options: EDACOptions, needs: Needs):
        viscous = ("viscous_shao_lo",) if needs.viscous else ()
        return explicit_stages(needs, ("continuity", "edac_pressure", "pressure_gradient",
                                       "gravity", *viscous))

    @classmethod
    def requires(cls, options: EDACOptions, needs: Needs):
        return wall_requirements(WALL_EXTRAPOLATED, purpose="wall pressure") if needs.walls else ()

    @classmethod
    def fields(cls, options: EDACOptions, needs: Needs) -> tuple[str, ...]:
        return (*super().fields(options, needs), *KickDriftKick.fields(cls.INTEGRATED))

    def __init__(self, options: EDACOptions, sim) -> None:
        super().__init__(options, sim)
        self.c0 = options.sound_speed_factor * sim.setup.velocity_scale
        self.nu_e = options.alpha_e * self.c0 * sim.h / 8.0
        self._rates = edac_rates(sim.kernel, sim.needs.viscous)
        self._kdk = KickDriftKick(sim, self.INTEGRATED)

    def initialise(self) -> None:
        sim, ps, nb = self.sim, self.sim.particles, self.sim.neighbors
        vwall, mu = self.walls_and_viscosity()
        self._rates(ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu, ps.kind, nb.start, nb.index,
                    sim.h, nb.px, nb.py, (0.1 * sim.h) ** 2, self.c0, self.nu_e,
                    sim.gravity[0], sim.gravity[1], ps.acc, ps.drho, ps.dp)

    def time_step_limits(self) -> dict[str, float]:
        return stability.explicit_limits(self.sim, self.options.cfl, self.c0)

    def sound_speed(self) -> float:
        return self.c0

    def step(self, dt: float) -> None:
        self._kdk.step(dt, self.initialise)

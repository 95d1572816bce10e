"""Time-step limits and the viscosity of stabilisation terms: the formulas schemes step with
and ``sphkit plan`` states (each scheme calls these from its ``time_step_limits``).

All in SI units: h in m, speeds in m/s, accelerations in m/s^2, kinematic viscosities in
m^2/s, time steps in s. A limit that does not apply (no speed, no viscosity) is ``inf``.
"""

from __future__ import annotations

import math

import numpy as np

from sphkit.api.particles import FLUID
from sphkit.api.state import Simulation

#: Monaghan's artificial viscosity alpha h c / K is a kinematic viscosity with K = 8 in 2D
#: and 10 in 3D (Monaghan 2005, Rep. Prog. Phys. 68:1703-1759, section 4.2 ff.)
MONAGHAN_DIVISOR = {2: 8.0, 3: 10.0}


def acoustic_limit(factor: float, h: float, c0: float, vmax: float) -> float:
    """factor h / (c0 + u_max): the acoustic CFL limit of a weakly-compressible scheme."""
    return factor * h / (c0 + vmax)


def advective_limit(factor: float, h: float, vmax: float) -> float:
    """factor h / u_max (inf at rest): the advective CFL limit."""
    return factor * h / vmax if vmax > 0 else math.inf


def viscous_limit(factor: float, h: float, nu: float) -> float:
    """factor h^2 / nu (inf for nu = 0): the explicit viscous diffusion limit."""
    return factor * h * h / nu if nu > 0 else math.inf


def acceleration_limit(factor: float, h: float, amax: float) -> float:
    """factor sqrt(h / |a|_max) (inf for a = 0): the body-force / acceleration limit."""
    return factor * math.sqrt(h / amax) if amax > 0 else math.inf


def monaghan_viscosity(alpha: float, h: float, c: float, dim: int = 2) -> float:
    """alpha h c / 8 (2D) or / 10 (3D), m^2/s: the kinematic viscosity equivalent to
    Monaghan's artificial viscosity with coefficient alpha and speed c in a shear flow."""
    return alpha * h * c / MONAGHAN_DIVISOR[dim]


#: the share of Monaghan's alpha h c / 8 that sphkit's artificial viscosity adds to a shear
#: flow: the term damps approaching pairs only (u_ab . r_ab < 0, sphkit.sph.terms), half the
#: pairs of a shear flow. Measured on the inviscid Taylor-Green vortex (wcsph, wendland_c2,
#: h = 1.5 dx, c0 = 10 m/s; docs/scripts/numerical_viscosity.py): 0.49-0.53 at dx = 0.05
#: and 0.025 m for alpha = 0.05-0.2
SHEAR_SHARE = 0.5


def shear_viscosity(alpha: float, h: float, c: float, dim: int = 2) -> float:
    """SHEAR_SHARE x alpha h c / 8 (2D), m^2/s: the kinematic viscosity sphkit's artificial
    viscosity adds to a shear flow (the dissipation ``sphkit plan`` compares with the
    physical viscosity). The full :func:`monaghan_viscosity` is its strength on
    approaching pairs, the one a viscous time-step limit must take."""
    return SHEAR_SHARE * monaghan_viscosity(alpha, h, c, dim)


def explicit_limits(sim: Simulation, cfl: float, c0: float, viscous_factor: float = 0.125
                    ) -> dict[str, float]:
    """The limits (s) of an explicit weakly-compressible scheme at the current state: the
    acoustic CFL ``cfl`` h / (c0 + u_max), u_max over the fluid rows, and the viscous
    ``viscous_factor`` h^2 / nu_max of the materials' largest kinematic viscosity (only the
    finite ones, named as ``sphkit plan`` prints them)."""
    ps = sim.particles
    vel = ps.vel[ps.kind == FLUID]
    vmax = float(np.sqrt((vel * vel).sum(axis=1).max())) if len(vel) else 0.0
    nu = sim.viscosity.max_kinematic() if sim.viscosity is not None else 0.0
    return finite({"acoustic CFL": acoustic_limit(cfl, sim.h, c0, vmax),
                   "viscous": viscous_limit(viscous_factor, sim.h, nu)})


def finite(limits: dict[str, float]) -> dict[str, float]:
    """The limits that apply (finite ones), in the order given."""
    return {k: v for k, v in limits.items() if math.isfinite(v)}

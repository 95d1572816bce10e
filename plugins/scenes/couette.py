"""Plane Couette flow, periodic in x: bottom wall fixed, top wall moving at u0.

The top wall's particles carry the velocity (u0, 0): the dummy-particle boundary takes each
wall particle's own ``vel`` as its prescribed velocity (v_w = 2 v_prescribed - fluid average),
and the WCSPH integrator gives walls zero acceleration, so the plate keeps u0 and translates
(wrapping through the periodic x boundary). The fluid starts at rest; its steady profile is
u = u0 y / L for ANY generalised-Newtonian rheology (uniform shear stress, hence uniform shear
rate u0 / L), and the Newtonian start-up is
:func:`sphkit.reference.analytic.couette_newtonian_transient`.
A body force gravity[0] (m/s^2) may be added (Couette-Poiseuille flow).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from sphkit.api.plugins import Block, Scene, SceneContext, SceneSetup
from sphkit.scenes.lattice import lattice
from sphkit_plugins.scenes._channel import (
    ChannelOptions,
    channel_probes,
    hydrostatic_start,
    periodic_length,
    velocity_scale,
)


class CouetteOptions(ChannelOptions):
    wall_velocity: float = Field(2.5e-5, allow_inf_nan=False,
                                 description="x velocity u0 of the top plate, m/s")


class Couette(Scene):
    """Fluid [0, length) x [0, L] at rest between a fixed wall (y < 0) and a plate (y > L)
    moving at u0 along x, periodic in x. Probes: ``velocity_profile`` (u in bins of y, m/s),
    ``kinetic_energy`` (J/m) and ``max_speed`` (m/s)."""

    name = "couette"
    description = "plane Couette flow: fixed bottom wall, top plate moving at u0, periodic in x"
    citation = "Morris, Fox & Zhu (1997), J. Comput. Phys. 136:214-226"
    Options = CouetteOptions

    @classmethod
    def build(cls, options: CouetteOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        dx, L, u0 = o.dx, o.width, o.wall_velocity
        F, gy = ctx.gravity
        length, _ = periodic_length(o.length, dx, ctx.wall_layers)
        t = ctx.wall_layers * dx
        fluid = lattice(0.0, 0.0, length, L, dx)
        bottom = lattice(0.0, -t, length, 0.0, dx)
        top = lattice(0.0, L, length, L + t, dx)
        plate = np.zeros_like(top)
        plate[:, 0] = u0
        rho = ctx.density(o.material)
        pressure = hydrostatic_start(rho, gy, L, fluid)
        rows = int(round(L / dx))
        probes = channel_probes(L, length, o.bins or rows)
        scale = velocity_scale(o.velocity_scale, abs(u0) + float(np.sqrt(abs(F) * L)),
                               cls.name)
        return SceneSetup(
            blocks=[Block(fluid, "fluid", o.material, pressure=pressure),
                    Block(bottom, "wall"),
                    Block(top, "wall", vel=plate)],
            domain=((-length, 2.0 * length), (-t - dx, L + t + dx)),
            dx=dx, velocity_scale=scale, length_scale=L,
            periodic=((0.0, length), None),
            probes=probes,
            attrs={"width": L, "length": length, "wall_velocity": u0, "body_force": F,
                   "density": rho, "rows": rows},
        )


def steady_profile(config, y: np.ndarray) -> np.ndarray:
    """Exact steady x velocity (m/s) at heights ``y`` (m) of a ``couette`` config.

    Without a body force (gravity[0] = 0) it is u0 y / L for any generalised-Newtonian
    rheology (uniform stress, hence uniform shear rate). With a body force F only the
    Newtonian case is linear and solved here: u0 y / L + F y (L - y) / (2 nu).
    """
    o = config.scene.options
    mat = config.material(o.material)
    y = np.asarray(y, dtype=np.float64)
    L, u0 = float(o.width), float(o.wall_velocity)
    F = float(config.gravity[0])
    u = u0 * y / L
    if F == 0.0:
        return u
    mu = mat.rheology.cls.constant_viscosity(mat.rheology.options)
    if mu is None or mu <= 0.0:
        raise NotImplementedError(
            "couette.steady_profile: with a body force the steady profile is solved only "
            f"for a Newtonian fluid (material {mat.name!r} is {mat.rheology.name!r})")
    return u + F * y * (L - y) / (2.0 * mu / mat.density)

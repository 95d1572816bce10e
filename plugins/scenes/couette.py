"""Plane Couette flow, periodic in x: bottom wall fixed, top wall moving at u0.

The top wall's particles carry the velocity (u0, 0): the dummy-particle boundary takes each
wall particle's own ``vel`` as its prescribed velocity (v_w = 2 v_prescribed - fluid average),
and the WCSPH integrator gives walls zero acceleration, so the plate keeps u0 and translates
(wrapping through the periodic x boundary). The fluid starts at rest; its steady profile is
u = u0 y / L for ANY generalised-Newtonian rheology (uniform shear stress, hence uniform shear
rate u0 / L), and the Newtonian start-up is :func:`sphkit.analytic.couette_newtonian_transient`.
A body force gravity[0] (m/s^2) may be added (Couette-Poiseuille flow).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

from sphkit.diagnostics import KineticEnergy, MaxSpeed
from sphkit.interfaces import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.lattice import lattice
from sphkit_plugins.scenes._probes import VelocityProfile
from sphkit_plugins.scenes.poiseuille import _velocity_scale, periodic_length, whole_spacings


class CouetteOptions(Options):
    width: float = Field(1.0e-3, gt=0, allow_inf_nan=False,
                         description="distance L between the plates, m")
    dx: float = Field(5.0e-5, gt=0, allow_inf_nan=False, description="particle spacing, m")
    wall_velocity: float = Field(2.5e-5, allow_inf_nan=False,
                                 description="x velocity u0 of the top plate, m/s")
    length: float | None = Field(
        None, gt=0, allow_inf_nan=False,
        description="periodic length along x, m (a whole number of dx; default "
                    "(4 layers + 4) dx)")
    material: str = Field("fluid", description="material of the fluid")
    velocity_scale: float | None = Field(
        None, gt=0, allow_inf_nan=False,
        description="velocity scale for the weakly-compressible sound speed, m/s (default "
                    "|u0| + sqrt(|F| L))")
    bins: int | None = Field(
        None, ge=1, description="bins of the velocity-profile probe across the channel "
                                "(default: one per particle row)")

    @model_validator(mode="after")
    def _fits(self):
        rows = whole_spacings(self.width, self.dx, "width")
        if rows < 4:
            raise ValueError(f"dx = {self.dx} m leaves {rows} particle rows across "
                             f"width = {self.width} m; at least 4 are needed")
        if self.length is not None:
            whole_spacings(self.length, self.dx, "length")
        return self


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
        pressure = rho * abs(gy) * (L - fluid[:, 1]) if gy != 0 else None
        rows = int(round(L / dx))
        probes = [
            VelocityProfile("velocity_profile", "m s-1", "x velocity averaged across x",
                            y0=0.0, y1=L, bins=o.bins or rows, x_label=0.5 * length),
            KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy per unit width"),
            MaxSpeed("max_speed", "m s-1", "largest fluid particle speed"),
        ]
        scale = _velocity_scale(o.velocity_scale, abs(u0) + float(np.sqrt(abs(F) * L)),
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

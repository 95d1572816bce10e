"""Body-force-driven plane Poiseuille flow, periodic in x: the channel-flow verification scene.

The driving acceleration is the config's gravity: ``gravity = [F, 0.0]`` drives the fluid
along x with F (m/s^2). Walls of the boundary plugin's layer count lie below y = 0 and above
y = L; the fluid starts at rest and tends to the steady profile of its rheology
(:func:`sphkit.reference.analytic.channel_flow`
with G = rho F and half-width L/2; for a Newtonian fluid
the start-up is :func:`sphkit.reference.analytic.poiseuille_newtonian_transient`).

With ``top = "free_surface"`` there is no upper wall: the fluid is a layer of depth L on a
wall, e.g. on an incline (``gravity = [g sin(theta), -g cos(theta)]``), whose steady profile
is the lower half of a channel of half-width L (the free surface carries no shear, like the
centreline).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from sphkit.api.errors import ConfigError
from sphkit.api.plugins import Block, Scene, SceneContext, SceneSetup
from sphkit.scenes.lattice import lattice
from sphkit_plugins.scenes._channel import (
    ChannelOptions,
    channel_probes,
    hydrostatic_start,
    periodic_length,
    velocity_scale,
)


class PoiseuilleOptions(ChannelOptions):
    top: Literal["wall", "free_surface"] = Field(
        "wall", description="'wall': closed channel (walls at y = 0 and y = L); "
                            "'free_surface': a layer of depth L on a wall")


class Poiseuille(Scene):
    """Fluid [0, length) x [0, L] at rest between walls at y = 0 and y = L (or on a wall, with
    a free surface at y = L), periodic in x, driven by the body force gravity[0] (m/s^2).
    Probes: ``velocity_profile`` (u in bins of y, m/s), ``kinetic_energy`` (J/m) and
    ``max_speed`` (m/s)."""

    name = "poiseuille"
    description = "plane Poiseuille flow driven by a body force, periodic in x"
    citation = "Morris, Fox & Zhu (1997), J. Comput. Phys. 136:214-226"
    Options = PoiseuilleOptions

    @classmethod
    def build(cls, options: PoiseuilleOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        dx, L = o.dx, o.width
        F, gy = ctx.gravity
        free = o.top == "free_surface"
        if free and not gy < 0:
            raise ConfigError(f"gravity = {list(ctx.gravity)}: scene 'poiseuille' with top = "
                              "'free_surface' needs a downward gravity component (gravity[1] "
                              "< 0) to hold the layer on its wall")
        length, _ = periodic_length(o.length, dx, ctx.wall_layers)
        t = ctx.wall_layers * dx
        fluid = lattice(0.0, 0.0, length, L, dx)
        walls = [lattice(0.0, -t, length, 0.0, dx)]
        if not free:
            walls.append(lattice(0.0, L, length, L + t, dx))
        rho = ctx.density(o.material)
        pressure = hydrostatic_start(rho, gy, L, fluid)
        rows = int(round(L / dx))
        probes = channel_probes(L, length, o.bins or rows)
        # sqrt(|F| L): an upper bound of a low-Reynolds channel flow's speed
        scale = velocity_scale(o.velocity_scale, math.sqrt(abs(F) * L), cls.name)
        top = L + (4.0 * L + 10 * dx if free else t + dx)
        return SceneSetup(
            blocks=[Block(fluid, "fluid", o.material, pressure=pressure),
                    Block(np.concatenate(walls), "wall")],
            domain=((-length, 2.0 * length), (-t - dx, top)),
            dx=dx, velocity_scale=scale, length_scale=L,
            periodic=((0.0, length), None),
            probes=probes,
            attrs={"width": L, "length": length, "body_force": F, "top": o.top,
                   "density": rho, "rows": rows},
        )


def steady_profile(config, y: np.ndarray) -> np.ndarray:
    """Exact steady x velocity (m/s) at heights ``y`` (m) of a ``poiseuille`` config.

    From :func:`sphkit.reference.analytic.channel_flow` with the config's rheology
    (first material the
    scene uses), G = rho F (F = gravity[0], m/s^2) and half-width L/2 (closed channel,
    centreline y = L/2) or L (``top = "free_surface"``: the free surface y = L is the
    centreline of a channel twice as deep). Works for any rheology plugin.
    """
    from sphkit.reference.analytic import channel_flow

    o = config.scene.options
    mat = config.material(o.material)
    F = float(config.gravity[0])
    L = float(o.width)
    if o.top == "free_surface":
        half, centre = L, L
    else:
        half, centre = 0.5 * L, 0.5 * L
    yc, uc = channel_flow(mat.rheology.cls, mat.rheology.options, mat.density * F, half,
                          n=8001)
    return np.interp(np.asarray(y, dtype=np.float64) - centre, yc, uc)

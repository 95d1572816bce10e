"""A sloshing tank: water released from the first sloshing mode's free surface.

The fluid fills [0, W] x [0, H + eta0(x)] with eta0 = a cos(pi x / W), the first mode of a
rectangular tank, and starts at rest with the hydrostatic pressure of that surface. Linear
theory (Lamb 1932, art. 257) gives the mode's angular frequency
omega^2 = g k tanh(k H), k = pi / W, so the elevation at the left wall oscillates as
a cos(omega t) while a / H and the damping stay small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import Field, model_validator

from sphkit.api import FLUID, Block, Options, Probe, Scene, SceneContext, SceneSetup, Simulation
from sphkit.scenes.lattice import box_walls, fill_polygon
from sphkit.scenes.probes import KineticEnergy, SurfaceElevation


class SloshingOptions(Options):
    width: float = Field(1.0, gt=0, allow_inf_nan=False, description="tank width W, m")
    depth: float = Field(0.5, gt=0, allow_inf_nan=False, description="still-water depth H, m")
    amplitude: float = Field(0.02, ge=0, allow_inf_nan=False,
                             description="initial elevation a at the walls, m")
    dx: float = Field(0.02, gt=0, allow_inf_nan=False, description="particle spacing, m")
    material: str = Field("water", description="material of the fluid")

    @model_validator(mode="after")
    def _fits(self) -> SloshingOptions:
        if self.amplitude >= self.depth:
            raise ValueError(f"amplitude = {self.amplitude} m must be below depth = "
                             f"{self.depth} m")
        if min(self.width, self.depth - self.amplitude) < 4 * self.dx:
            raise ValueError(f"dx = {self.dx} m leaves fewer than 4 particles across the fluid")
        return self


@dataclass
class CentreOfMassX(Probe):
    """Horizontal position (m) of the fluid's centre of mass, relative to ``x0``: smooth in
    time (no lattice quantisation), and for the first mode proportional to the wall elevation."""

    x0: float = 0.0

    def __call__(self, sim: Simulation) -> float:
        ps = sim.particles
        idx = ps.indices(FLUID)
        return float(np.average(ps.pos[idx, 0], weights=ps.m[idx]) - self.x0)


def sloshing_frequency(width: float, depth: float, g: float) -> float:
    """Angular frequency (rad/s) of the first linear sloshing mode."""
    k = math.pi / width
    return math.sqrt(g * k * math.tanh(k * depth))


class SloshingTank(Scene):
    """First-mode sloshing in a closed rectangular tank (walls left, bottom, right).
    Probes: elevation at the two walls (m), the fluid's centre of mass x - W/2 (m), fluid
    kinetic energy (J/m)."""

    name = "sloshing_tank"
    description = "first-mode sloshing in a rectangular tank (linear-theory period)"
    citation = "Lamb (1932), Hydrodynamics, art. 257"
    Options = SloshingOptions

    @classmethod
    def build(cls, options: SloshingOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        x = np.linspace(0.0, o.width, 65)
        surface = o.depth + o.amplitude * np.cos(np.pi * x / o.width)
        vertices = np.vstack([[0.0, 0.0], [o.width, 0.0], np.column_stack([x, surface])[::-1]])
        fluid = fill_polygon(vertices, o.dx)
        g = abs(ctx.gravity[1])
        eta = o.depth + o.amplitude * np.cos(np.pi * fluid[:, 0] / o.width)
        pressure = ctx.density(o.material) * g * np.maximum(eta - fluid[:, 1], 0.0)
        top = 1.5 * (o.depth + o.amplitude)
        walls = box_walls(0.0, 0.0, o.width, top, o.dx, ctx.wall_layers)
        t = (ctx.wall_layers + 1) * o.dx
        # gauges one spacing inside each wall, where the highest particle is a wall-side one
        gauges = np.array([o.dx, o.width - o.dx])
        return SceneSetup(
            blocks=[Block(fluid, "fluid", o.material, pressure=pressure), Block(walls, "wall")],
            domain=((-t, o.width + t), (-t, 2.0 * top)),
            dx=o.dx,
            velocity_scale=math.sqrt(g * o.depth),
            length_scale=o.depth,
            probes=[SurfaceElevation("elevation", "m", "free-surface elevation at the walls",
                                     points=gauges, still_level=o.depth, dx=o.dx),
                    CentreOfMassX("centre_of_mass_x", "m", "fluid centre of mass, x - W/2",
                                  x0=0.5 * o.width),
                    KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy")],
            attrs={"sloshing_omega": sloshing_frequency(o.width, o.depth, g)},
        )

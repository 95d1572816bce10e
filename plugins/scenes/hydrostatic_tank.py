"""A tank of fluid at rest: the test of hydrostatic pressure and of spurious motion."""

import math

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.plugins import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.scenes.lattice import box_walls, lattice, whole_spacings
from sphkit.scenes.probes import KineticEnergy, MaxSpeed, PressurePoints


class TankOptions(Options):
    width: float = Field(1.0, gt=0, description="tank inner width, m")
    depth: float = Field(0.5, gt=0, description="fluid depth H, m")
    tank_height: float | None = Field(None, gt=0,
                                      description="wall height, m (default 1.2 x depth)")
    dx: float = Field(0.02, gt=0, allow_inf_nan=False, description="particle spacing, m")
    material: str = Field("water", description="material of the fluid")
    initial_pressure: str = Field(
        "hydrostatic", pattern="^(hydrostatic|zero)$",
        description="'hydrostatic' (rho g (H - y)) or 'zero' (the reference paper's start)")

    @model_validator(mode="after")
    def _fits(self):
        if self.tank_height is not None and self.tank_height < self.depth:
            raise ValueError(f"tank_height = {self.tank_height} m is below depth = "
                             f"{self.depth} m")
        if min(self.width, self.depth) < 4 * self.dx:
            raise ValueError(f"dx = {self.dx} m leaves fewer than 4 particles across the tank")
        for what in ("width", "depth", "tank_height"):
            if getattr(self, what) is not None:
                whole_spacings(getattr(self, what), self.dx, what)  # LatticeRoundingWarning
        if self.tank_height is None:
            whole_spacings(1.2 * self.depth, self.dx, "tank_height (default 1.2 x depth)")
        return self


class HydrostaticTank(Scene):
    """Fluid [0, width] x [0, depth] at rest in a tank with walls left, bottom, right.
    Probes: kinetic energy, max speed, pressure at five depths on the centreline."""

    name = "hydrostatic_tank"
    description = "fluid at rest in a tank (hydrostatic pressure, no spurious motion)"
    citation = "Adami, Hu & Adams (2012), J. Comput. Phys. 231:7057-7075, sec. 4.1"
    Options = TankOptions

    @classmethod
    def build(cls, options: TankOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        dx = o.dx
        top = o.tank_height or 1.2 * o.depth
        fluid = lattice(0.0, 0.0, o.width, o.depth, dx)
        walls = box_walls(0.0, 0.0, o.width, top, dx, ctx.wall_layers)
        g = abs(ctx.gravity[1])
        rho = ctx.density(o.material)
        p = rho * g * (o.depth - fluid[:, 1]) if o.initial_pressure == "hydrostatic" else None
        depths = np.linspace(0.1, 0.9, 5) * o.depth
        t = ctx.wall_layers * dx
        return SceneSetup(
            blocks=[Block(fluid, "fluid", o.material, pressure=p), Block(walls, "wall")],
            domain=((-t - dx, o.width + t + dx), (-t - dx, top + o.depth + t)),
            dx=dx,
            velocity_scale=math.sqrt(2 * max(g, 1e-12) * o.depth),
            length_scale=o.depth,
            probes=[KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy"),
                    MaxSpeed("max_speed", "m s-1", "largest fluid particle speed"),
                    PressurePoints("pressure", "Pa", "pressure on the centreline",
                                   points=np.column_stack([np.full(5, o.width / 2), depths]))],
            attrs={"depth": o.depth, "width": o.width},
        )

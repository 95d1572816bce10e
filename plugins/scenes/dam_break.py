"""Dam break over a dry bed: a water column at rest against the left wall of a tank."""

import math

from pydantic import Field, model_validator

from sphkit.api.plugins import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.scenes.lattice import box_walls, lattice, whole_spacings
from sphkit.scenes.probes import ColumnHeight, FrontPosition, KineticEnergy


class DamBreakOptions(Options):
    column_width: float = Field(0.146, gt=0, description="initial column width L, m")
    column_height: float = Field(0.292, gt=0, description="initial column height H, m")
    tank_length: float = Field(0.584, gt=0, description="tank inner length, m")
    tank_height: float = Field(0.35, gt=0, description="tank inner height (wall height), m")
    dx: float = Field(0.005, gt=0, allow_inf_nan=False, description="particle spacing, m")
    material: str = Field("water", description="material of the column")

    @model_validator(mode="after")
    def _fits(self):
        if self.column_width > self.tank_length:
            raise ValueError(f"column_width = {self.column_width} m is larger than "
                             f"tank_length = {self.tank_length} m; the column must fit in the tank")
        if self.column_height > self.tank_height:
            raise ValueError(f"column_height = {self.column_height} m is larger than "
                             f"tank_height = {self.tank_height} m; the column must fit in the tank")
        if min(self.column_width, self.column_height) < 4 * self.dx:
            raise ValueError(f"dx = {self.dx} m leaves fewer than 4 particles across the column "
                             f"({self.column_width} x {self.column_height} m)")
        for what in ("column_width", "column_height", "tank_length", "tank_height"):
            whole_spacings(getattr(self, what), self.dx, what)  # LatticeRoundingWarning
        return self


class DamBreak(Scene):
    """Column L x H at x in [0, L] on the bed of a tank [0, tank_length] x [0, tank_height]
    with walls left, bottom and right; hydrostatic initial pressure. Probes: surge front
    ``front`` (m from the left wall) and residual column height ``column_height`` at the back
    wall (m)."""

    name = "dam_break"
    description = "water column collapsing in a tank (Martin & Moyce 1952; Koshizuka & Oka 1996)"
    citation = "Koshizuka & Oka (1996), Nucl. Sci. Eng. 123:421-434"
    Options = DamBreakOptions

    @classmethod
    def build(cls, options: DamBreakOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        dx = o.dx
        fluid = lattice(0.0, 0.0, o.column_width, o.column_height, dx)
        walls = box_walls(0.0, 0.0, o.tank_length, o.tank_height, dx, ctx.wall_layers)
        # hydrostatic start; the scheme turns p into a consistent density
        rho = ctx.density(o.material)
        pressure = rho * abs(ctx.gravity[1]) * (o.column_height - fluid[:, 1])
        t = ctx.wall_layers * dx
        probes = [
            FrontPosition("front", "m", "surge front position from the back wall", dx=dx),
            ColumnHeight("column_height", "m", "residual water height at the back wall",
                         x0=0.0, band=2 * dx, dx=dx),
            KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy per unit width"),
        ]
        return SceneSetup(
            blocks=[Block(fluid, "fluid", o.material, pressure=pressure),
                    Block(walls, "wall")],
            domain=((-t - dx, o.tank_length + t + dx), (-t - dx, 4.0 * o.tank_height + t)),
            dx=dx,
            velocity_scale=math.sqrt(2 * max(abs(ctx.gravity[1]), 1e-12) * o.column_height),
            length_scale=o.column_height,
            probes=probes,
            attrs={"column_width": o.column_width, "column_height": o.column_height},
        )

"""Submarine sand landslide of Rzadkiewicz, Mariotti & Heinrich (1997)."""

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.plugins import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.scenes.lattice import distance_to_polygon, inside_polygon, whole_spacings
from sphkit.scenes.probes import FrontPosition, KineticEnergy, SurfaceElevation
from sphkit_plugins.scenes._slope import layout, triangle_on_slope


class RzadkiewiczOptions(Options):
    depth: float = Field(1.6, gt=0, description="still-water depth over the flat bed, m")
    angle: float = Field(45.0, gt=10, lt=80, description="slope angle, deg")
    leg: float = Field(0.65, gt=0, description="legs of the sand triangle, m")
    length: float = Field(4.0, gt=0, description="channel length from the shoreline, m")
    dx: float = Field(0.02, gt=0, allow_inf_nan=False, description="particle spacing, m")
    water: str = Field("water", description="material of the water")
    sand: str = Field("sand", description="material of the sand body")
    gauges: list[float] | None = Field(
        None, description="x of free-surface gauges, m (default every 0.05 m up to length)")

    @model_validator(mode="after")
    def _fits(self):
        run = self.depth  # at 45 degrees; checked generally below
        import math

        run = self.depth / math.tan(math.radians(self.angle))
        if self.length < run + 4 * self.dx:
            raise ValueError(f"length = {self.length} m must exceed the slope's run "
                             f"{run:.3g} m (depth / tan(angle)) to leave a flat bed")
        if self.leg * math.tan(math.radians(self.angle)) >= self.depth:
            raise ValueError(f"leg = {self.leg} m: the sand triangle is taller than the depth")
        for what in ("depth", "length"):  # the still level and the far wall
            whole_spacings(getattr(self, what), self.dx, what)  # LatticeRoundingWarning
        return self


class RzadkiewiczLandslide(Scene):
    """Sand: a right triangle with legs ``leg`` whose hypotenuse lies on the slope and whose
    top is at the still-water surface; water over the slope and a flat bed. Probes: the
    free-surface elevation above still water at the gauges (m), the sand front (largest x of
    sand, m) and the sand top outline (m above the bed) at the same x."""

    name = "rzadkiewicz_landslide"
    description = "submarine sand slide on a 45 degree slope (Rzadkiewicz et al. 1997)"
    citation = "Rzadkiewicz, Mariotti & Heinrich (1997), J. Waterway Port Coastal Ocean Eng. " \
               "123:163-172"
    Options = RzadkiewiczOptions

    @classmethod
    def build(cls, options: RzadkiewiczOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        water, walls = layout(o.depth, o.angle, o.length, o.dx, ctx.wall_layers)
        tri = triangle_on_slope(o.depth, o.angle, o.leg, o.depth)
        # points on the triangle's edges (its hypotenuse lies on the slope's lattice line)
        # are sand: the even-odd test alone decides them by rounding
        in_sand = (inside_polygon(water, tri)
                   | (distance_to_polygon(water, tri) < 1e-6 * o.dx))
        sand = water[in_sand]
        water = water[~in_sand]
        g = abs(ctx.gravity[1])
        p_w = ctx.density(o.water) * g * (o.depth - water[:, 1])
        p_s = ctx.density(o.water) * g * (o.depth - sand[:, 1])
        gauges = np.asarray(o.gauges if o.gauges is not None
                            else np.arange(0.05, o.length - o.dx, 0.05))
        probes = [
            SurfaceElevation("surface", "m", "free-surface elevation above still water",
                             points=gauges, still_level=o.depth, dx=o.dx, material=o.water),
            SurfaceElevation("water_level", "m", "free-surface height above the flat bed "
                             "(the h of the reference paper's statistics)", points=gauges,
                             still_level=0.0, dx=o.dx, material=o.water),
            FrontPosition("sand_front", "m", "largest x reached by sand", dx=o.dx,
                          material=o.sand),
            SurfaceElevation("sand_top", "m", "top of the sand body above the bed",
                             points=gauges, still_level=0.0, dx=o.dx, material=o.sand),
            KineticEnergy("kinetic_energy", "J m-1", "kinetic energy of all fluid"),
        ]
        t = ctx.wall_layers * o.dx
        return SceneSetup(
            blocks=[Block(water, "fluid", o.water, pressure=p_w),
                    Block(sand, "fluid", o.sand, pressure=p_s), Block(walls, "wall")],
            domain=((walls[:, 0].min() - o.depth, o.length + 2 * t),
                    (-2 * t, 3 * o.depth)),
            dx=o.dx, velocity_scale=float(np.sqrt(2 * g * o.depth)), length_scale=o.depth,
            probes=probes,
            attrs={"depth": o.depth, "angle": o.angle, "leg": o.leg, "sand_vertices":
                   tri.tolist()},
        )

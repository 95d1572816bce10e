"""Submarine rigid landslide of Heinrich (1992): a triangular prism sliding down a slope."""

import math

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.plugins import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.scenes.lattice import fill_polygon, remove_overlaps, whole_spacings
from sphkit.scenes.probes import KineticEnergy, SurfaceElevation
from sphkit_plugins.scenes._slope import layout, triangle_on_slope


class HeinrichOptions(Options):
    depth: float = Field(1.0, gt=0, description="still-water depth over the flat bed, m")
    angle: float = Field(45.0, gt=10, lt=80, description="slope angle, deg")
    leg: float = Field(0.5, gt=0, description="legs of the triangular prism, m")
    submergence: float = Field(0.01, ge=0, description="depth of the prism's top face, m")
    density: float = Field(2000.0, gt=0, description="prism density, kg/m^3 (140 kg over "
                           "0.55 m width in the experiment)")
    length: float = Field(20.0, gt=0, description="channel length from the shoreline, m")
    dx: float = Field(0.018, gt=0, allow_inf_nan=False, description="particle spacing, m")
    water: str = Field("water", description="material of the water")
    gauges: list[float] | None = Field(
        None, description="x of free-surface gauges, m (default every 0.05 m up to 4 m)")

    @model_validator(mode="after")
    def _fits(self):
        run = self.depth / math.tan(math.radians(self.angle))
        if self.length < run + 4 * self.dx:
            raise ValueError(f"length = {self.length} m must exceed the slope's run {run:.3g} m")
        if self.submergence + self.leg * math.tan(math.radians(self.angle)) >= self.depth:
            raise ValueError("the prism does not fit under water: submergence + leg height "
                             f"must be below depth = {self.depth} m")
        for what in ("depth", "length"):  # the still level and the far wall
            whole_spacings(getattr(self, what), self.dx, what)  # LatticeRoundingWarning
        return self


class HeinrichSlide(Scene):
    """A rigid prism (body block ``prism``) whose hypotenuse lies on the slope and whose top
    face is ``submergence`` below the surface; pair it with ``[[bodies]] name =
    "incline_slide", body = "prism"`` and ``travel`` = :meth:`travel` (to the foot)."""

    name = "heinrich_slide"
    description = "rigid triangular prism sliding down a 45 degree slope (Heinrich 1992)"
    citation = "Heinrich (1992), J. Waterway Port Coastal Ocean Eng. 118:249-266"
    Options = HeinrichOptions

    @staticmethod
    def travel(options: HeinrichOptions) -> float:
        """Distance (m) along the slope from the start until the prism's lowest corner
        reaches the flat bed."""
        o = options
        a = math.radians(o.angle)
        low = o.depth - o.submergence - o.leg * math.tan(a)  # height of the lowest corner
        return low / math.sin(a)

    @classmethod
    def build(cls, options: HeinrichOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        water, walls = layout(o.depth, o.angle, o.length, o.dx, ctx.wall_layers)
        top = o.depth - o.submergence
        tri = triangle_on_slope(o.depth, o.angle, o.leg, top)
        prism = fill_polygon(tri, o.dx)
        prism = remove_overlaps(prism, walls, o.dx)
        water = remove_overlaps(water, prism, 1.5 * o.dx)
        g = abs(ctx.gravity[1])
        p_w = ctx.density(o.water) * g * (o.depth - water[:, 1])
        gauges = np.asarray(o.gauges if o.gauges is not None
                            else np.arange(0.05, min(o.length, 4.0) - o.dx, 0.05))
        t = ctx.wall_layers * o.dx
        return SceneSetup(
            blocks=[Block(water, "fluid", o.water, pressure=p_w), Block(walls, "wall"),
                    Block(prism, "body", body="prism", density=o.density)],
            domain=((walls[:, 0].min() - o.depth, o.length + 2 * t), (-2 * t, 3 * o.depth)),
            dx=o.dx, velocity_scale=float(np.sqrt(2 * g * o.depth)), length_scale=o.depth,
            probes=[SurfaceElevation("surface", "m", "free-surface elevation above still water",
                                     points=gauges, still_level=o.depth, dx=o.dx,
                                     material=o.water),
                    SurfaceElevation("water_level", "m", "free-surface height above the flat "
                                     "bed", points=gauges, still_level=0.0, dx=o.dx,
                                     material=o.water),
                    KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy")],
            attrs={"depth": o.depth, "angle": o.angle, "travel": cls.travel(o),
                   "prism_vertices": tri.tolist()},
        )

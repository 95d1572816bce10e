"""A scene assembled from primitives: fluid blocks and walls from rectangles, polygons and
open boxes, listed in the config."""

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.errors import ConfigError
from sphkit.api.plugins import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.scenes.hydrostatic import column_hydrostatic
from sphkit.scenes.lattice import (
    box_walls,
    distance_to_polygon,
    fill_polygon,
    inside_polygon,
    lattice,
    remove_overlaps,
    whole_spacings,
)
from sphkit.scenes.probes import FrontPosition, KineticEnergy


class Rectangle(Options):
    shape: Literal["rectangle"]
    x0: float = Field(description="left edge, m")
    y0: float = Field(description="bottom edge, m")
    x1: float = Field(description="right edge, m")
    y1: float = Field(description="top edge, m")
    material: str = Field("", description="material (fluid blocks only)")

    @model_validator(mode="after")
    def _ordered(self):
        if not (self.x1 > self.x0 and self.y1 > self.y0):
            raise ValueError(f"rectangle needs x1 > x0 and y1 > y0; got x0={self.x0}, "
                             f"x1={self.x1}, y0={self.y0}, y1={self.y1}")
        return self

    def points(self, dx: float) -> np.ndarray:
        return lattice(self.x0, self.y0, self.x1, self.y1, dx)

    def vertices(self) -> np.ndarray:
        return np.array([[self.x0, self.y0], [self.x1, self.y0], [self.x1, self.y1],
                         [self.x0, self.y1]])


class Polygon(Options):
    shape: Literal["polygon"]
    vertices: list[tuple[float, float]] = Field(min_length=3, description="(x, y) corners, m")
    material: str = Field("", description="material (fluid blocks only)")

    def points(self, dx: float) -> np.ndarray:
        return fill_polygon(np.array(self.vertices), dx)

    def verts(self) -> np.ndarray:
        return np.array(self.vertices)


class Box(Options):
    shape: Literal["box"]
    x0: float = Field(description="inner left edge, m")
    y0: float = Field(description="inner bottom edge, m")
    x1: float = Field(description="inner right edge, m")
    y1: float = Field(description="inner top edge, m")
    sides: list[Literal["left", "right", "bottom", "top"]] = Field(
        ["left", "bottom", "right"], description="which sides have walls")


Fluid = Annotated[Rectangle | Polygon, Field(discriminator="shape")]
Wall = Annotated[Rectangle | Polygon | Box, Field(discriminator="shape")]


class GeometryOptions(Options):
    dx: float = Field(gt=0, allow_inf_nan=False, description="particle spacing, m")
    fluids: list[Fluid] = Field(min_length=1, description="fluid blocks")
    walls: list[Wall] = Field(default_factory=list, description="solid walls")
    velocity_scale: float | None = Field(
        None, gt=0, description="velocity scale, m/s (default sqrt(2 g H) of the fluid height)")
    initial_pressure: Literal["zero", "hydrostatic"] = Field(
        "zero", description="pressure at the start: zero, or hydrostatic, the weight of the "
        "fluid above each particle in its lattice column (p = g sum rho dy, with each "
        "material's density: layers of several fluids start in balance)")

    @model_validator(mode="after")
    def _materials(self):
        for i, f in enumerate(self.fluids):
            if not f.material:
                raise ValueError(f"fluids[{i}] needs material = <name of a [[materials]] table>")
        for group in ("fluids", "walls"):  # a rectangle or box spans whole spacings
            for i, s in enumerate(getattr(self, group)):
                if isinstance(s, Rectangle | Box):
                    whole_spacings(s.x1 - s.x0, self.dx, f"{group}[{i}].x1 - x0")
                    whole_spacings(s.y1 - s.y0, self.dx, f"{group}[{i}].y1 - y0")
        return self


class Geometry(Scene):
    """Fluid blocks and walls from primitives (docs/geometry.md). Solid rectangles and
    polygons keep the particle rows within ``layers`` x dx of their surface. Overlaps: fluid
    inside a solid wall or within dx/2 of a wall particle is removed; where blocks of the same
    kind overlap, the one listed first keeps its particles (a later block loses those within
    dx/2 of an earlier one), so no two particles share a place."""

    name = "geometry"
    description = "fluid and walls from rectangles, polygons and open boxes"
    citation = "sphkit"
    Options = GeometryOptions

    @classmethod
    def build(cls, options: GeometryOptions, ctx: SceneContext) -> SceneSetup:
        dx = options.dx
        depth = ctx.wall_layers * dx
        walls = np.zeros((0, 2))
        solids = []  # outlines of solid walls: fluid inside them is removed
        for w in options.walls:
            if isinstance(w, Box):
                pts = box_walls(w.x0, w.y0, w.x1, w.y1, dx, ctx.wall_layers, tuple(w.sides))
            else:
                verts = w.vertices() if isinstance(w, Rectangle) else w.verts()
                solids.append(verts)
                pts = w.points(dx)
                pts = pts[distance_to_polygon(pts, verts) < depth]
            walls = np.concatenate([walls, remove_overlaps(pts, walls, dx)])
        blocks = []
        fluid_all = []
        placed = np.zeros((0, 2))
        for i, f in enumerate(options.fluids):
            pts = remove_overlaps(f.points(dx), walls, dx)
            for verts in solids:
                pts = pts[~inside_polygon(pts, verts)]
            pts = remove_overlaps(pts, placed, dx)
            if len(pts) == 0:
                raise ConfigError(
                    f"scene.fluids.{i} ({f.shape}) lays no fluid particle at dx = {dx:g} m: "
                    "it is smaller than dx, inside a wall or covered by fluid blocks listed "
                    "before it (geometry scene)")
            placed = np.concatenate([placed, pts])
            blocks.append(Block(pts, "fluid", f.material))
            fluid_all.append(pts)
        g = max(abs(ctx.gravity[1]), 1e-12)
        if options.initial_pressure == "hydrostatic":
            rho = np.concatenate([np.full(len(b.pos), ctx.density(b.material)) for b in blocks])
            p = column_hydrostatic(np.concatenate(fluid_all), rho, dx, abs(ctx.gravity[1]))
            cut = np.cumsum([len(b.pos) for b in blocks])[:-1]
            for b, pb in zip(blocks, np.split(p, cut), strict=True):
                b.pressure = pb
        blocks.append(Block(walls, "wall"))
        allpts = np.concatenate([*fluid_all, walls])
        lo = allpts.min(axis=0) - 2 * dx
        hi = allpts.max(axis=0) + 2 * dx
        span = hi - lo
        fl = np.concatenate(fluid_all)
        height = float(fl[:, 1].max() - fl[:, 1].min()) if len(fl) else dx
        return SceneSetup(
            blocks=blocks,
            domain=((lo[0] - span[0], hi[0] + span[0]), (lo[1] - span[1], hi[1] + 2 * span[1])),
            dx=dx,
            velocity_scale=options.velocity_scale or math.sqrt(2 * g * height),
            length_scale=height,
            probes=[FrontPosition("front", "m", "largest x reached by fluid", dx=dx),
                    KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy")],
        )

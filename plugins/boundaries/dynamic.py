"""Dynamic boundary particles (DualSPHysics style): fixed wall particles whose density
follows the continuity equation and whose pressure follows the scheme's equation of state,
so fluid approaching a wall compresses it and is pushed back."""

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from sphkit.api.plugins import WALL_CONTINUITY, Boundary, Options
from sphkit_plugins.boundaries._loops import adami_loop


class DynamicOptions(Options):
    layers: int | None = Field(
        None, ge=1, le=8,
        description="rows of wall particles (default: enough to cover the kernel support)")
    initial_pressure: Literal["extrapolated", "rest"] = Field(
        "extrapolated", description="wall pressure at the start: extrapolated from the "
        "fluid's initial pressure as dummy_particles does (Adami et al. 2012, hydrostatic "
        "term included), the scheme giving the walls the matching density; rest: walls "
        "start at rho0 (p = 0), so fluid resting on them at a hydrostatic start falls in "
        "until they compress (10 g at the bottom row of a 0.5 m tank at t = 0)")


class DynamicBoundary(Boundary):
    """Wall particles integrated with the continuity equation (positions fixed)."""

    name = "dynamic"
    description = "wall particles obeying the continuity equation (no extrapolation)"
    citation = "Crespo, Gomez-Gesteira & Dalrymple (2007), CMC 5:173-184"
    Options = DynamicOptions
    #: the velocity the viscous terms see at walls: the wall particles' own (zero), plus the
    #: scene's wall_velocity for a wall that slides in place
    provides: ClassVar[tuple[str, ...]] = ("vel_wall",)
    capabilities: ClassVar[tuple[str, ...]] = (WALL_CONTINUITY,)

    @classmethod
    def wall_layers(cls, options: DynamicOptions, support_over_dx: float) -> int:
        return options.layers or max(1, math.ceil(support_over_dx - 1e-9))

    def __init__(self, options, sim):
        super().__init__(options, sim)
        ps = sim.particles
        if sim.needs.walls:  # what ``provides`` declares, allocated when there are walls
            ps.add_field("vel_wall", (2,))
        self._extrapolate = (adami_loop(sim.kernel, True)
                             if options.initial_pressure == "extrapolated" else None)

    def initialise(self) -> None:
        """With ``initial_pressure = 'extrapolated'``: wall and body pressure (Pa) from the
        fluid's initial pressure, p_w = (sum_f p_f W + g . sum_f rho_f r_wf W) / sum_f W
        (0 where no fluid is in reach); the velocity the viscous terms see is set by
        ``update`` as always."""
        sim = self.sim
        ps = sim.particles
        walls = ps.solids()
        if self._extrapolate is None or len(walls) == 0:
            return
        nb = sim.neighbors
        scratch = np.zeros_like(ps.vel)
        material = ps.material.copy()  # the walls keep their own material
        self._extrapolate(walls, ps.pos, ps.vel, ps.vel, ps.rho, ps.p, ps.kind, material,
                          nb.start, nb.index, sim.h, nb.px, nb.py, sim.gravity[0],
                          sim.gravity[1], scratch, np.zeros(1))  # depth: linear is off

    def update(self) -> None:
        """vel_wall = vel (+ wall_velocity where a scene lets a wall slide in place)."""
        ps = self.sim.particles
        if not ps.has("vel_wall"):
            return
        if ps.has("wall_velocity"):
            np.add(ps.vel, ps.wall_velocity, out=ps.vel_wall)
        else:
            ps.vel_wall[:] = ps.vel

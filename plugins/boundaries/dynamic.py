"""Dynamic boundary particles (DualSPHysics style): fixed wall particles whose density
follows the continuity equation and whose pressure follows the scheme's equation of state,
so fluid approaching a wall compresses it and is pushed back."""

import math
from typing import ClassVar

import numpy as np
from pydantic import Field

from sphkit.api.plugins import WALL_CONTINUITY, Boundary, Options


class DynamicOptions(Options):
    layers: int | None = Field(
        None, ge=1, le=8,
        description="rows of wall particles (default: enough to cover the kernel support)")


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

    def update(self) -> None:
        """vel_wall = vel (+ wall_velocity where a scene lets a wall slide in place)."""
        ps = self.sim.particles
        if not ps.has("vel_wall"):
            return
        if ps.has("wall_velocity"):
            np.add(ps.vel, ps.wall_velocity, out=ps.vel_wall)
        else:
            ps.vel_wall[:] = ps.vel

"""Dynamic boundary particles (DualSPHysics style): fixed wall particles whose density
follows the continuity equation and whose pressure follows the scheme's equation of state,
so fluid approaching a wall compresses it and is pushed back."""

import math

import numpy as np
from pydantic import Field

from sphkit.api.plugins import Boundary, Options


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
    wall_density = "continuity"

    @classmethod
    def wall_layers(cls, options: DynamicOptions, support_over_dx: float) -> int:
        return options.layers or max(1, math.ceil(support_over_dx - 1e-9))

    def __init__(self, options, sim):
        super().__init__(options, sim)
        ps = sim.particles
        self.vwall = ps.vel
        if ps.has("wall_velocity"):
            # a wall sliding in place: the viscous terms see vel + wall_velocity ("vel_wall")
            self.vwall = ps.add_field("vel_wall", (2,))

    def update(self) -> None:
        """Walls with a prescribed surface velocity: vel_wall = vel + wall_velocity."""
        ps = self.sim.particles
        if ps.has("wall_velocity"):
            np.add(ps.vel, ps.wall_velocity, out=ps.vel_wall)

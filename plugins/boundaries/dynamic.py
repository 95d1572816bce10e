"""Dynamic boundary particles (DualSPHysics style): fixed wall particles whose density
follows the continuity equation and whose pressure follows the scheme's equation of state,
so fluid approaching a wall compresses it and is pushed back."""

import math
from typing import ClassVar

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
    #: no fields: the viscous terms see the wall particles' own velocity (zero)
    provides: ClassVar[tuple[str, ...]] = ()
    capabilities: ClassVar[tuple[str, ...]] = (WALL_CONTINUITY,)

    @classmethod
    def wall_layers(cls, options: DynamicOptions, support_over_dx: float) -> int:
        return options.layers or max(1, math.ceil(support_over_dx - 1e-9))

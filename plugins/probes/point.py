"""``point``: a particle field at fixed points, kernel-averaged (Shepard-normalised)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import Field, field_validator

from sphkit.api.plugins import Options
from sphkit.api.probes import PROBE_FIELDS, ProbeContext, ProbePlugin, Snapshot
from sphkit_plugins.probes._options import FieldName, Position, field_description
from sphkit_plugins.probes._sums import kernel_sums, selection


class PointOptions(Options):
    field: FieldName = Field("p", description=field_description("default p"))
    points: list[Position] = Field(
        min_length=1, description="(x, y) positions, m: [[x, y], ...] (or one [x, y])")
    include_walls: bool = Field(
        False, description="also average over wall and body particles (their p is the "
        "boundary plugin's extrapolated pressure); default: fluid particles only")

    @field_validator("points", mode="before")
    @classmethod
    def _one_point(cls, value: Any) -> Any:
        if (isinstance(value, list | tuple) and len(value) == 2
                and all(isinstance(v, int | float) for v in value)):
            return [value]
        return value


class PointProbe(ProbePlugin):
    """f(x_k) = sum_j V_j W_kj f_j / sum_j V_j W_kj over the particles within the kernel
    support of each point x_k (V_j = m_j / rho_j); NaN where none is. The Shepard
    normalisation makes the average exact for a constant field and, where the support is
    full, for a linear one; near a wall or a free surface the truncated support moves the
    effective sampling point up to ~h into the fluid (see docs/probes.md)."""

    name = "point"
    description = "a particle field at points: Shepard-normalised kernel average"
    citation = "Monaghan (2005), Rep. Prog. Phys. 68:1703, sec. 2 (kernel interpolation)"
    Options = PointOptions
    example_options: ClassVar[dict] = {"points": [[0.05, 0.05]]}

    def __init__(self, options: PointOptions, context: ProbeContext,
                 where: str = "probe") -> None:
        super().__init__(options, context, where)
        self._points = np.asarray(options.points, dtype=float).reshape(-1, 2)
        for k, pt in enumerate(self._points):
            self.check_point(f"points[{k}]", pt)

    def reads(self) -> tuple[str, ...]:
        return (self.options.field,)

    @property
    def units(self) -> str:
        return PROBE_FIELDS[self.options.field][0]

    @property
    def long_name(self) -> str:
        return f"{PROBE_FIELDS[self.options.field][1]} at points (kernel average)"

    @property
    def points(self) -> np.ndarray:
        return self._points

    def sample(self, snap: Snapshot) -> np.ndarray:
        rows = selection(snap, self.options.include_walls)
        return kernel_sums(self.context, snap, self._points, rows,
                           snap.field(self.options.field))[1]

"""``wall_force``: the pressure force (N per m of width) of the fluid on a wall segment."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from sphkit.api.errors import ConfigError
from sphkit.api.plugins import Options
from sphkit.api.probes import ProbeContext, ProbePlugin, Snapshot
from sphkit_plugins.probes._options import Position
from sphkit_plugins.probes._sums import kernel_sums, selection


class WallForceOptions(Options):
    start: Position = Field(description="first end of the wall segment (x, y), m")
    end: Position = Field(description="last end (x, y), m; the fluid is on the left going "
                                      "from start to end")
    component: Literal["normal", "x", "y"] = Field(
        "normal", description="normal: along the normal n pointing from the fluid into the "
        "wall (positive when the fluid pushes the wall); x or y: that component")
    n: int | None = Field(None, ge=1, description="quadrature points along the segment "
                                                  "(default: one per dx / 2)")
    include_walls: bool = Field(
        False, description="also average the pressure over wall particles; default: fluid "
        "particles only")


class WallForceProbe(ProbePlugin):
    """F = sum_q p(s_q) ds n (N/m): the pressure p, kernel-averaged as by ``point`` at the
    midpoints s_q of ``n`` equal pieces of length ds, integrated along the segment (midpoint
    rule); where no particle is within the support (above the fluid) p is 0. n is the unit
    normal (t_y, -t_x) of the direction t from ``start`` to ``end``. The pressure is the
    run's ``p`` as stored (gauge pressure for the built-in schemes, 0 at a free surface)."""

    name = "wall_force"
    description = "pressure force on a wall segment, N/m: p integrated along it"
    citation = "force per unit width F = int p n ds (e.g. Batchelor 1967, sec. 1.3)"
    Options = WallForceOptions
    example_options: ClassVar[dict] = {"start": (0.1, 0.0), "end": (0.1, 0.12)}

    def __init__(self, options: WallForceOptions, context: ProbeContext,
                 where: str = "probe") -> None:
        super().__init__(options, context, where)
        self.check_point("start", options.start)
        self.check_point("end", options.end)
        a, b = np.asarray(options.start, float), np.asarray(options.end, float)
        length = float(np.hypot(*(b - a)))
        if length <= 0.0:
            raise ConfigError(f"{where}: start and end are the same point {list(a)}; a wall "
                              "segment needs a length > 0")
        n = options.n or max(1, int(np.ceil(length / (0.5 * context.dx))))
        s = (np.arange(n) + 0.5) / n
        self._quad = a + s[:, None] * (b - a)
        self._ds = length / n
        t = (b - a) / length
        self._normal = np.array([t[1], -t[0]])

    def reads(self) -> tuple[str, ...]:
        return ("p",)

    @property
    def units(self) -> str:
        return "N m-1"

    @property
    def long_name(self) -> str:
        return f"pressure force on a wall segment per unit width ({self.options.component})"

    def sample(self, snap: Snapshot) -> float:
        rows = selection(snap, self.options.include_walls)
        p = kernel_sums(self.context, snap, self._quad, rows, snap.field("p"))[1]
        force = np.sum(np.nan_to_num(p, nan=0.0)) * self._ds * self._normal
        c = self.options.component
        if c == "normal":
            return float(force @ self._normal)
        return float(force[0 if c == "x" else 1])

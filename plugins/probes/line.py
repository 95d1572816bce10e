"""``line``: a particle field at n equally spaced points along a segment."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from sphkit.api.plugins import Options
from sphkit.api.probes import PROBE_FIELDS, ProbeContext, ProbePlugin, Snapshot
from sphkit_plugins.probes._options import FieldName, Position, field_description
from sphkit_plugins.probes._sums import kernel_sums, selection


class LineOptions(Options):
    field: FieldName = Field("u", description=field_description("default u"))
    start: Position = Field(description="first end of the segment (x, y), m")
    end: Position = Field(description="last end of the segment (x, y), m")
    n: int = Field(ge=2, description="number of points, both ends included (at least 2)")
    include_walls: bool = Field(
        False, description="also average over wall and body particles; default: fluid only")


class LineProbe(ProbePlugin):
    """The ``point`` average at ``n`` points from ``start`` to ``end`` (ends included),
    e.g. a velocity profile across a channel."""

    name = "line"
    description = "a particle field at n points along a segment: kernel average"
    citation = "Monaghan (2005), Rep. Prog. Phys. 68:1703, sec. 2 (kernel interpolation)"
    Options = LineOptions
    example_options: ClassVar[dict] = {"start": (0.05, 0.01), "end": (0.05, 0.09), "n": 5}

    def __init__(self, options: LineOptions, context: ProbeContext,
                 where: str = "probe") -> None:
        super().__init__(options, context, where)
        self.check_point("start", options.start)
        self.check_point("end", options.end)
        s = np.linspace(0.0, 1.0, options.n)[:, None]
        a, b = np.asarray(options.start, float), np.asarray(options.end, float)
        self._points = a + s * (b - a)

    def reads(self) -> tuple[str, ...]:
        return (self.options.field,)

    @property
    def units(self) -> str:
        return PROBE_FIELDS[self.options.field][0]

    @property
    def long_name(self) -> str:
        return f"{PROBE_FIELDS[self.options.field][1]} along a line (kernel average)"

    @property
    def points(self) -> np.ndarray:
        return self._points

    def sample(self, snap: Snapshot) -> np.ndarray:
        rows = selection(snap, self.options.include_walls)
        return kernel_sums(self.context, snap, self._points, rows,
                           snap.field(self.options.field))[1]

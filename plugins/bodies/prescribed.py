"""A body whose displacement is prescribed as a time series (linear interpolation)."""

from typing import ClassVar

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.plugins import Body, Options


class PrescribedOptions(Options):
    body: str = Field(description="scene body block this moves")
    times: list[float] = Field(min_length=2, description="times of the series, s (increasing)")
    x: list[float] = Field(description="x displacement of the body at each time, m")
    y: list[float] = Field(description="y displacement of the body at each time, m")

    @model_validator(mode="after")
    def _shape(self):
        if not (len(self.times) == len(self.x) == len(self.y)):
            raise ValueError(f"times, x and y need equal lengths; got {len(self.times)}, "
                             f"{len(self.x)}, {len(self.y)}")
        if np.any(np.diff(self.times) <= 0):
            raise ValueError(f"times must increase strictly; got {self.times}")
        return self


class Prescribed(Body):
    """Displacement d(t) interpolated linearly in the series; the body moves with the
    velocity (d(t + dt) - d(t)) / dt over each step, so it lands exactly on the series.
    Held at the last value after the series ends."""

    name = "prescribed"
    description = "displacement prescribed by a time series"
    citation = "sphkit"
    Options = PrescribedOptions
    #: the motion ignores the fluid force (one-way coupling)
    capabilities: ClassVar[tuple[str, ...]] = ()

    def _at(self, t: float) -> np.ndarray:
        o = self.options
        return np.array([np.interp(t, o.times, o.x), np.interp(t, o.times, o.y)])

    def advance(self, t: float, dt: float, force: np.ndarray) -> np.ndarray:
        new = self._at(t + dt)
        self.velocity = (new - self._at(t)) / dt
        self.displacement = new
        return self.velocity

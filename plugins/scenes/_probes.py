"""Probes shared by the channel-flow scenes (poiseuille, couette).

:class:`VelocityProfile` is generic (any scene with a flow along x whose profile across y is
of interest); if other scenes need it, it belongs in :mod:`sphkit.scenes.probes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphkit.api.particles import FLUID
from sphkit.api.probes import Probe


def bin_edges(y0: float, y1: float, bins: int) -> np.ndarray:
    """``bins + 1`` equally spaced edges (m) of the interval [y0, y1]."""
    return np.linspace(y0, y1, bins + 1)


@dataclass
class VelocityProfile(Probe):
    """x velocity u (m/s) of the fluid averaged in ``bins`` equal bins of y over [y0, y1] (m).

    ``points`` are the bin centres as (x, y) pairs with x = ``x_label`` (m, a nominal station
    for the output coordinates; the average is over all x, the flow being uniform in x).
    A bin without fluid particles gives NaN. Vectorised (``np.bincount``), no particle loop.
    """

    y0: float = 0.0
    y1: float = 1.0
    bins: int = 10
    x_label: float = 0.0
    component: int = 0  # 0: u (x velocity), 1: v

    def __post_init__(self) -> None:
        if self.bins < 1 or not self.y1 > self.y0:
            raise ValueError(f"VelocityProfile needs bins >= 1 and y1 > y0; got bins = "
                             f"{self.bins}, y0 = {self.y0}, y1 = {self.y1}")
        edges = bin_edges(self.y0, self.y1, self.bins)
        centres = 0.5 * (edges[:-1] + edges[1:])
        self.points = np.column_stack([np.full(self.bins, self.x_label), centres])

    @property
    def centres(self) -> np.ndarray:
        """Bin centres in y (m)."""
        return np.asarray(self.points)[:, 1]

    def __call__(self, sim) -> np.ndarray:
        ps = sim.particles
        idx = ps.indices(FLUID)
        return binned_mean(ps.pos[idx, 1], ps.vel[idx, self.component], self.y0, self.y1,
                           self.bins)


def binned_mean(y: np.ndarray, values: np.ndarray, y0: float, y1: float,
                bins: int) -> np.ndarray:
    """Mean of ``values`` in ``bins`` equal bins of ``y`` over [y0, y1]; NaN where empty.

    Points outside [y0, y1] are ignored; y = y1 falls in the last bin.
    """
    y = np.asarray(y, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    k = np.floor((y - y0) / (y1 - y0) * bins).astype(np.int64)
    k[y == y1] = bins - 1
    inside = (k >= 0) & (k < bins)
    count = np.bincount(k[inside], minlength=bins)
    total = np.bincount(k[inside], weights=values[inside], minlength=bins)
    out = np.full(bins, np.nan)
    filled = count > 0
    out[filled] = total[filled] / count[filled]
    return out

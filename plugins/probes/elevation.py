"""``elevation``: free-surface elevation at gauge x positions, from a kernel-sum threshold."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from sphkit.api.plugins import Options
from sphkit.api.probes import ProbeContext, ProbePlugin, Snapshot
from sphkit_plugins.probes._sums import kernel_sums, selection


class ElevationOptions(Options):
    gauges: list[float] = Field(min_length=1, description="gauge x positions, m")
    threshold: float = Field(
        0.5, gt=0.0, lt=1.0, description="kernel sum sum_j V_j W that marks the surface, "
        "dimensionless (1 inside the fluid, 1/2 at a flat surface)")
    still_level: float = Field(0.0, allow_inf_nan=False,
                               description="y (m) subtracted from the surface height")
    spacing: float | None = Field(
        None, gt=0.0, description="vertical sampling step, m (default dx / 4)")


class ElevationProbe(ProbePlugin):
    """Surface height y_s - still_level (m) at each gauge: y_s is the highest y on the gauge's
    vertical where the fluid kernel sum S(y) = sum_j V_j W(x_g - x_j) reaches ``threshold``
    (S sampled every ``spacing``, linearly interpolated between samples); NaN where no fluid
    reaches it.

    Why a kernel-sum threshold rather than the highest particle near the gauge: it is
    continuous in time as particles cross the gauge (the highest particle within a band
    jumps by up to dx as the band's population changes); a lone splash droplet is not taken
    for the surface (S is at most V W(0) = 0.27 for the cubic spline, 0.33 for Wendland C2
    at h = 1.3 dx, less at larger h); and at rest S = 1/2 falls on the fill height itself,
    where the top particle row sits dx/2 lower (S is the half-space integral of the kernel
    there).
    """

    name = "elevation"
    description = "free-surface elevation at gauges: where the fluid kernel sum is 1/2"
    citation = "Shepard sum sum_j V_j W = 1/2 on a flat free surface (half-space limit)"
    Options = ElevationOptions
    example_options: ClassVar[dict] = {"gauges": [0.05]}

    def __init__(self, options: ElevationOptions, context: ProbeContext,
                 where: str = "probe") -> None:
        super().__init__(options, context, where)
        (x0, x1), (y0, _) = context.domain
        for k, x in enumerate(options.gauges):
            self.check_point(f"gauges[{k}]", (x, y0))
        self._x = np.asarray(options.gauges, dtype=float)
        self._dy = options.spacing or context.dx / 4.0

    @property
    def units(self) -> str:
        return "m"

    @property
    def long_name(self) -> str:
        return "free-surface elevation at gauges (fluid kernel sum threshold)"

    @property
    def points(self) -> np.ndarray:
        return self._x

    def sample(self, snap: Snapshot) -> np.ndarray:
        ctx = self.context
        rows = selection(snap, False)
        out = np.full(len(self._x), np.nan)
        if len(rows) == 0:
            return out
        rc = ctx.kernel.support * ctx.h
        (_, _), (ylo, yhi) = ctx.domain
        fy = snap.pos[rows, 1]
        lo = max(ylo, float(fy.min()) - rc)
        hi = min(yhi, float(fy.max()) + rc)
        ny = int(np.floor((hi - lo) / self._dy)) + 2
        y = lo + self._dy * np.arange(ny)
        s = np.stack([kernel_sums(ctx, snap, np.column_stack([np.full(ny, x), y]), rows)[0]
                      for x in self._x])  # per gauge: each sees only its strip of particles
        above = s >= self.options.threshold
        has = above.any(axis=1)
        top = ny - 1 - np.argmax(above[:, ::-1], axis=1)  # highest sample at the threshold
        g = np.flatnonzero(has)
        k = top[g]
        ys = y[k]
        inner = k < ny - 1
        gi, ki = g[inner], k[inner]
        s0, s1 = s[gi, ki], s[gi, ki + 1]
        frac = (s0 - self.options.threshold) / (s0 - s1)
        ys[inner] = y[ki] + frac * self._dy
        out[g] = ys - self.options.still_level
        return out

"""Ready-made probes for scenes: surge front, column height, surface elevation, kinetic
energy, largest speed, pressure at points (the base class is :class:`sphkit.api.Probe`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sphkit.api.particles import FLUID
from sphkit.api.probes import Probe

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation


def _fluid(sim: Simulation, material: str | None) -> np.ndarray:
    ps = sim.particles
    idx = ps.indices(FLUID)
    if material is not None:
        k = sim.config.material_names.index(material)
        idx = idx[ps.material[idx] == k]
    return idx


@dataclass
class FrontPosition(Probe):
    """Largest x (m) reached by fluid, measured from ``origin``: max x_i + dx/2 - origin."""

    origin: float = 0.0
    dx: float = 0.0
    material: str | None = None

    def __call__(self, sim: Simulation) -> float:
        idx = _fluid(sim, self.material)
        return float(sim.particles.pos[idx, 0].max() + 0.5 * self.dx - self.origin)


@dataclass
class ColumnHeight(Probe):
    """Height (m) of fluid above ``base`` within ``band`` (m) of x = ``x0``."""

    x0: float = 0.0
    band: float = 0.0
    base: float = 0.0
    dx: float = 0.0

    def __call__(self, sim: Simulation) -> float:
        idx = _fluid(sim, None)
        pos = sim.particles.pos[idx]
        near = np.abs(pos[:, 0] - self.x0) < self.band
        if not near.any():
            return 0.0
        return float(pos[near, 1].max() + 0.5 * self.dx - self.base)


@dataclass
class SurfaceElevation(Probe):
    """Free-surface elevation (m) above ``still_level`` at each x in ``points``: the highest
    fluid particle within dx of the gauge, plus dx/2."""

    still_level: float = 0.0
    dx: float = 0.0
    material: str | None = None

    def __call__(self, sim: Simulation) -> np.ndarray:
        idx = _fluid(sim, self.material)
        pos = sim.particles.pos[idx]
        out = np.full(len(self.points), np.nan)
        for k, x in enumerate(self.points):
            near = np.abs(pos[:, 0] - x) < self.dx
            if near.any():
                out[k] = pos[near, 1].max() + 0.5 * self.dx - self.still_level
        return out


@dataclass
class KineticEnergy(Probe):
    """Kinetic energy of the fluid: total (J/m) or, with ``mean=True``, the mean of
    (u^2 + v^2)/2 over fluid particles (m^2/s^2)."""

    mean: bool = False

    def __call__(self, sim: Simulation) -> float:
        ps = sim.particles
        idx = ps.indices(FLUID)
        v2 = np.sum(ps.vel[idx] ** 2, axis=1)
        if self.mean:
            return float(0.5 * v2.mean())
        return float(0.5 * np.sum(ps.m[idx] * v2))


@dataclass
class MaxSpeed(Probe):
    """Largest fluid particle speed (m/s)."""

    def __call__(self, sim: Simulation) -> float:
        ps = sim.particles
        idx = ps.indices(FLUID)
        return float(np.sqrt(np.max(np.sum(ps.vel[idx] ** 2, axis=1))))


@dataclass
class PressurePoints(Probe):
    """Pressure (Pa) at fixed points: Shepard-normalised kernel average of fluid particles."""

    def __call__(self, sim: Simulation) -> np.ndarray:
        from scipy.spatial import cKDTree

        ps = sim.particles
        idx = ps.indices(FLUID)
        pos = ps.pos[idx]
        rc = sim.kops.support * sim.h
        tree = cKDTree(pos)
        out = np.full(len(self.points), np.nan)
        for k, pt in enumerate(np.asarray(self.points)):
            near = tree.query_ball_point(pt, rc)
            if not near:
                continue
            near = np.asarray(near)
            r = np.linalg.norm(pos[near] - pt, axis=1)
            w = np.array([sim.kops.w(float(ri), sim.h) for ri in r])
            vol = ps.m[idx][near] / ps.rho[idx][near]
            wsum = np.sum(vol * w)
            if wsum > 0:
                out[k] = np.sum(vol * w * ps.p[idx][near]) / wsum
        return out

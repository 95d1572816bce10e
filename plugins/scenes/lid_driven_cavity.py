"""Lid-driven cavity: a square of fluid closed by walls on all four sides, the top wall
sliding along x at the lid speed U while its particles stay in place.

The lid is a wall block with a prescribed ``wall_velocity`` (U, 0): the boundary plugin
imposes it on the fluid (no-slip) and the scheme never moves the lid's particles, which keep
``vel = 0``. The fluid starts at rest. The Reynolds number Re = rho U L / mu is set by the
material's viscosity; the optional ``reynolds`` option sets nothing and is checked against
it, so a config cannot claim one Re and run another. The steady centreline profiles are
compared with Ghia, Ghia & Shin (1982), shipped as ``ghia1982_u_vertical_centerline`` and
``ghia1982_v_horizontal_centerline`` in :mod:`sphkit.reference.data`
(:func:`ghia_profiles`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.errors import ConfigError
from sphkit.api.particles import FLUID
from sphkit.api.plugins import Block, Options, Scene, SceneContext, SceneSetup
from sphkit.api.probes import Probe
from sphkit.scenes.lattice import box_walls, lattice, whole_spacings
from sphkit.scenes.probes import KineticEnergy, MaxSpeed

#: Reynolds numbers tabulated by Ghia et al. (1982)
GHIA_REYNOLDS = (100, 400, 1000, 3200, 5000, 7500, 10000)


def ghia_profiles(reynolds: float) -> dict[str, np.ndarray]:
    """Ghia et al. (1982) centreline data at one of their Reynolds numbers, nondimensional
    (cavity side 1, lid speed 1, lid at y = 1): ``y``, ``u`` (u on the vertical centreline
    x = 1/2, Table I) and ``x``, ``v`` (v on the horizontal centreline y = 1/2, Table II),
    ordered by coordinate, the wall end points included."""
    from sphkit.reference.data import load

    re = int(round(reynolds))
    if re not in GHIA_REYNOLDS or abs(reynolds - re) > 1e-9 * re:
        raise ConfigError(f"reynolds = {reynolds!r}: Ghia et al. (1982) tabulate Re = "
                          f"{', '.join(map(str, GHIA_REYNOLDS))}")
    u = load("ghia1982_u_vertical_centerline")
    v = load("ghia1982_v_horizontal_centerline")
    iu = np.argsort(u["y"])
    iv = np.argsort(v["x"])
    col = f"Re{re}"
    return {"y": u["y"][iu], "u": u[col][iu], "x": v["x"][iv], "v": v[col][iv]}


def _ghia_stations() -> tuple[np.ndarray, np.ndarray]:
    """The interior Ghia stations (nondimensional): y of Table I and x of Table II, the
    wall end points (0 and 1) left out."""
    g = ghia_profiles(100)
    y, x = g["y"], g["x"]
    return y[(y > 0) & (y < 1)], x[(x > 0) & (x < 1)]


@dataclass
class VelocityPoints(Probe):
    """One velocity component (m/s) of the fluid at fixed ``points`` (m): the Shepard
    kernel average sum_b V_b u_b W(r_b - x) / sum_b V_b W(r_b - x) over fluid particles b
    within the kernel support (NaN where none is). Near a wall the average sees fluid on one
    side only, as any SPH interpolation does."""

    component: int = 0  # 0: u (x velocity), 1: v

    def __call__(self, sim) -> np.ndarray:
        from scipy.spatial import cKDTree

        ps = sim.particles
        idx = ps.indices(FLUID)
        pts = np.asarray(self.points, dtype=float)
        tree = cKDTree(ps.pos[idx])
        rc = sim.kops.support * sim.h
        pairs = cKDTree(pts).sparse_distance_matrix(tree, rc, output_type="coo_matrix")
        w = np.fromiter((sim.kops.w(float(r), sim.h) for r in pairs.data), float,
                        count=pairs.nnz)
        b = idx[pairs.col]
        vw = w * ps.m[b] / ps.rho[b]
        den = np.bincount(pairs.row, weights=vw, minlength=len(pts))
        num = np.bincount(pairs.row, weights=vw * ps.vel[b, self.component],
                          minlength=len(pts))
        out = np.full(len(pts), np.nan)
        ok = den > 0
        out[ok] = num[ok] / den[ok]
        return out


class CavityOptions(Options):
    length: float = Field(1.0, gt=0, allow_inf_nan=False, description="cavity side L, m")
    lid_velocity: float = Field(1.0, gt=0, allow_inf_nan=False,
                                description="lid speed U along +x, m/s")
    dx: float = Field(0.02, gt=0, allow_inf_nan=False, description="particle spacing, m")
    material: str = Field("fluid", description="material of the fluid")
    reynolds: float | None = Field(
        None, gt=0, description="Re = rho U L / mu: sets nothing (the material's viscosity "
        "does); if given, it must match what the material gives, to 1e-6")

    @model_validator(mode="after")
    def _fits(self):
        n = self.length / self.dx
        if n < 8:
            raise ValueError(f"dx = {self.dx} m leaves {n:.3g} < 8 particles across the "
                             f"cavity (length = {self.length} m)")
        # the lid and the walls sit on the lattice: the side must be whole
        whole_spacings(self.length, self.dx, "length", strict=True)
        return self


def reynolds_number(options: CavityOptions, ctx: SceneContext) -> float:
    """rho U L / mu of the scene's material (inf for an inviscid one); checks the
    ``reynolds`` option against it."""
    o = options
    rho = ctx.density(o.material)
    mu = ctx.viscosities.get(o.material)
    if mu is None:
        if o.reynolds is not None:
            raise ConfigError(
                f"scene.reynolds = {o.reynolds:g}: a Reynolds number is defined here only for "
                f"a constant viscosity, and material {o.material!r} has a shear-rate dependent "
                "one; drop scene.reynolds")
        return math.nan
    re = math.inf if mu == 0 else rho * o.lid_velocity * o.length / mu
    if o.reynolds is not None and not math.isclose(re, o.reynolds, rel_tol=1e-6):
        need = rho * o.lid_velocity * o.length / o.reynolds
        raise ConfigError(
            f"scene.reynolds = {o.reynolds:g}: must equal rho U L / mu = {re:.6g} of material "
            f"{o.material!r} (rho = {rho:g} kg/m^3, mu = {mu:g} Pa s, U = {o.lid_velocity:g} "
            f"m/s, L = {o.length:g} m); the material's viscosity sets Re: use mu = {need:.6g} "
            "Pa s, or drop scene.reynolds")
    return re


class LidDrivenCavity(Scene):
    """Fluid [0, L] x [0, L] at rest, walls on all sides; the wall rows above y = L (the
    corners included) slide at U along x and stay in place. Probes: ``u_centreline`` (u at
    x = L/2 at Ghia's interior y stations, m/s), ``v_centreline`` (v at y = L/2 at Ghia's
    interior x stations, m/s), both Shepard kernel averages, ``kinetic_energy`` (J/m) and
    ``max_speed`` (m/s)."""

    name = "lid_driven_cavity"
    description = "square cavity, the top wall sliding in place at the lid speed"
    citation = "Ghia, Ghia & Shin (1982), J. Comput. Phys. 48:387-411"
    Options = CavityOptions

    @classmethod
    def build(cls, options: CavityOptions, ctx: SceneContext) -> SceneSetup:
        o = options
        L, U, dx = o.length, o.lid_velocity, o.dx
        re = reynolds_number(o, ctx)
        rho = ctx.density(o.material)
        fluid = lattice(0.0, 0.0, L, L, dx)
        walls = box_walls(0.0, 0.0, L, L, dx, ctx.wall_layers,
                          ("left", "right", "bottom", "top"))
        on_lid = walls[:, 1] > L
        gy = ctx.gravity[1]
        pressure = rho * gy * (fluid[:, 1] - L) if gy else None
        ys, xs = _ghia_stations()
        t = ctx.wall_layers * dx
        return SceneSetup(
            blocks=[Block(fluid, "fluid", o.material, pressure=pressure),
                    Block(walls[~on_lid], "wall"),
                    Block(walls[on_lid], "wall", wall_velocity=(U, 0.0))],
            domain=((-t - L, L + t + L), (-t - L, L + t + L)),
            dx=dx, velocity_scale=U, length_scale=L,
            probes=[
                VelocityPoints("u_centreline", "m s-1", "u on the vertical centreline",
                               points=np.column_stack([np.full(len(ys), 0.5 * L), ys * L]),
                               component=0),
                VelocityPoints("v_centreline", "m s-1", "v on the horizontal centreline",
                               points=np.column_stack([xs * L, np.full(len(xs), 0.5 * L)]),
                               component=1),
                KineticEnergy("kinetic_energy", "J m-1", "fluid kinetic energy"),
                MaxSpeed("max_speed", "m s-1", "largest fluid particle speed")],
            attrs={"length": L, "lid_velocity": U, "reynolds": re, "density": rho},
        )

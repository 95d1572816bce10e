"""The viscosity stage shared by every scheme: shear rate (only when some material the scene
uses has a shear-rate-dependent viscosity) and per-particle apparent viscosity from each
material's rheology."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sphkit.api.particles import FLUID
from sphkit.sph.jit import jit
from sphkit.sph.kernel_ops import GRADIENT_FORMS, velocity_gradient_loop

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation


class ViscosityStage:
    """Keeps ``mu`` (Pa s) up to date on fluid particles; walls borrow the fluid's mu in the
    viscous pair terms. Allocates ``shear_rate`` (1/s) only if a rheology needs it."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        ps = sim.particles
        self.mu = ps.add_field("mu")
        self._variable: list[tuple[int, object, object]] = []
        # assembly's per-material decision (sim.needs.materials): a material without
        # particles, or at a constant viscosity, needs no strain rate
        for k, (mat, need) in enumerate(zip(sim.config.materials, sim.needs.materials,
                                            strict=True)):
            if need.constant_mu is not None:
                self.mu[ps.material == k] = need.constant_mu
            elif need.used:
                self._variable.append((k, mat.rheology.cls, mat.rheology.options))
        self.mu[ps.kind != FLUID] = 0.0
        self.needs_strain_rate = bool(self._variable)
        if self.needs_strain_rate:
            ps.add_field("shear_rate")
            ps.add_field("grad_v", (4,))
            self._gradient = velocity_gradient_loop(sim.kernel)
        self.gradient_form = "standard"

    def use_gradient(self, form: str) -> None:
        """Choose the velocity gradient the strain rate is taken from, one of
        :data:`sphkit.sph.kernel_ops.GRADIENT_FORMS` (a scheme's option; "standard" until
        called)."""
        if form not in GRADIENT_FORMS:
            raise ValueError(f"velocity gradient form {form!r}: one of {GRADIENT_FORMS}")
        self.gradient_form = form
        if self.needs_strain_rate:
            self._gradient = velocity_gradient_loop(self.sim.kernel, form)

    def update(self, vwall: np.ndarray) -> None:
        """Recompute shear rate and mu from the current velocities (``vwall`` for walls)."""
        if not self.needs_strain_rate:
            return
        sim = self.sim
        ps = sim.particles
        nb = sim.neighbors
        fluid = ps.indices(FLUID)
        self._gradient(fluid, ps.pos, ps.vel, vwall, ps.kind, ps.rho, ps.m, nb.start, nb.index,
                       sim.h, nb.px, nb.py, ps.grad_v, ps.shear_rate)
        for k, cls, params in self._variable:
            rows = fluid[ps.material[fluid] == k]
            ps.mu[rows] = cls.viscosity(ps.shear_rate[rows], params)

    def max_kinematic(self) -> float:
        """Largest mu / rho over fluid particles (m^2/s)."""
        ps = self.sim.particles
        return _max_kinematic(ps.mu, ps.rho, ps.kind)


@jit
def _max_kinematic(mu, rho, kind):
    out = 0.0
    for i in range(mu.shape[0]):
        if kind[i] == 0:
            nu = mu[i] / rho[i]
            if nu > out:
                out = nu
    return out

"""The body stage: rigid bodies made of body particles, moved by body plugins.

Body particles act on the fluid like moving wall particles (the boundary plugin sets their
pressure and viscous velocity; they carry their body's velocity). This stage sums the force
the fluid exerts on each body, the reaction of the pressure and viscous terms the fluid
particles feel from the body particles (the scheme's own terms, ``Scheme.body_terms``), and
asks each body plugin for its new velocity.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sphkit.api.errors import ConfigError, did_you_mean
from sphkit.api.particles import BODY
from sphkit.api.probes import Probe
from sphkit.sph import terms
from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation


@functools.cache
def body_force_loop(kernel, momentum, viscous):
    """Force on each body particle b from fluid particles f (N/m): the reaction of the
    pressure and viscous terms ``momentum`` = (pressure, viscous) that the fluid equations of
    the scheme use (``Scheme.body_terms``), summed by
    :func:`sphkit.sph.terms.body_reaction`:

    F_b = -sum_f m_f (-C_fb grad_f W_fb + K_fb (u_f - u_b^visc)),

    C_fb = pressure(m_b, rho_f, rho_b, p_f, p_b), K_fb = viscous(m_b, rho_f, rho_b, mu_f,
    mu_f, r_fb . grad_f W_fb, r^2, eta^2) (the body particle takes the fluid's viscosity, as
    walls do); with ``viscous`` False the viscous term is left out. For the mass forms
    (``terms.MASS_FORMS``) this is -sum_f m_b m_f (p_b/rho_b^2 + p_f/rho_f^2) grad_b W_bf
    minus the reaction of the Shao-Lo term (21); for the volume forms the same with V = m/rho.
    """
    pair = kernel_ops(kernel).pair
    pressure, viscous_term = momentum.pressure, momentum.viscous
    reaction = terms.body_reaction(pressure, viscous_term if viscous else None)

    @jit(parallel=True)
    def body_force(rows, pos, vel, vwall, rho, p, m, mu, kind, start, index, h, px, py, eta2,
                   out):
        for t in prange(rows.shape[0]):
            b = rows[t]
            fx = 0.0
            fy = 0.0
            for k in range(start[b], start[b + 1]):
                f = index[k]
                if kind[f] != 0:
                    continue
                dx, dy, r2, fr = pair(pos, f, b, px, py, h)  # r_fb
                if fr == 0.0:
                    continue
                mu_f = mu[f] if viscous else 0.0
                gx, gy = reaction(m[f], m[b], rho[f], rho[b], p[f], p[b], mu_f, fr * dx,
                                  fr * dy, fr * r2, r2, eta2, vel[f, 0] - vwall[b, 0],
                                  vel[f, 1] - vwall[b, 1])
                fx += gx
                fy += gy
            out[t, 0] = fx
            out[t, 1] = fy

    return body_force


_BODY_PROBES = (("displacement_x", "m", "body displacement along x"),
                ("displacement_y", "m", "body displacement along y"),
                ("velocity_x", "m s-1", "body velocity along x"),
                ("velocity_y", "m s-1", "body velocity along y"),
                ("force_x", "N m-1", "fluid force on the body along x, per m of width"),
                ("force_y", "N m-1", "fluid force on the body along y, per m of width"))


@dataclass
class _BodyProbe(Probe):
    index: int = 0
    quantity: str = ""

    def __call__(self, sim: Simulation) -> float:
        stage = sim.body_stage
        body = stage.bodies[self.index]
        what, axis = self.quantity.rsplit("_", 1)
        ax = 0 if axis == "x" else 1
        if what == "displacement":
            return float(body.displacement[ax])
        if what == "velocity":
            return float(body.velocity[ax])
        return float(stage.last_force[self.index, ax])


class BodyStage:
    """Holds the body plugin instances and moves their particles."""

    def __init__(self, sim: Simulation, labels: np.ndarray) -> None:
        self.sim = sim
        ps = sim.particles
        self.body_index = ps.add_field("body", (), np.int16, -1)
        known = sorted(set(labels[labels != ""]))
        self.bodies = []
        for k, choice in enumerate(sim.config.bodies):
            label = choice.options.body
            if label not in known:
                raise ConfigError(
                    f"bodies.{k}.body = {label!r}: the scene has no body block of that name."
                    f"{did_you_mean(label, known)} Scene bodies: {', '.join(known) or '(none)'}")
            rows = np.flatnonzero(labels[ps.id] == label)
            self.body_index[rows] = k
            mass = float(ps.m[rows].sum())
            centroid = ps.pos[rows].mean(axis=0)
            self.bodies.append(choice.cls(choice.options, sim, mass, centroid))
        # the body force is the reaction of the scheme's own pressure and viscous terms
        scheme = sim.config.scheme
        momentum = terms.MomentumTerms(*scheme.cls.body_terms(scheme.options, sim.needs))
        self._loop = body_force_loop(sim.kernel, momentum, sim.needs.viscous)
        sim.setup.probes.extend(_BodyProbe(f"{b.options.body}_{q}", units, long, k, q)
                                for k, b in enumerate(self.bodies)
                                for q, units, long in _BODY_PROBES)
        self._mu = np.zeros(1)
        self.last_force = np.zeros((len(self.bodies), 2))

    def forces(self, vwall: np.ndarray, eta2: float) -> np.ndarray:
        """Fluid force on each body (N/m), shape (n_bodies, 2)."""
        sim = self.sim
        ps = sim.particles
        rows = ps.indices(BODY)
        out = np.zeros((len(rows), 2))
        if len(rows):
            nb = sim.neighbors
            mu = ps.mu if sim.needs.viscous else self._mu
            self._loop(rows, ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu, ps.kind, nb.start,
                       nb.index, sim.h, nb.px, nb.py, eta2, out)
        owner = self.body_index[rows]
        force = np.zeros((len(self.bodies), 2))
        for axis in range(2):
            force[:, axis] = np.bincount(owner[owner >= 0], out[owner >= 0, axis],
                                         minlength=len(self.bodies))
        self.last_force = force
        return force

    def advance(self, t: float, dt: float, force: np.ndarray) -> None:
        """Ask each body for its velocity over [t, t + dt] and give it to its particles."""
        ps = self.sim.particles
        rows = ps.indices(BODY)
        owner = self.body_index[rows]
        for k, body in enumerate(self.bodies):
            v = body.advance(t, dt, force[k])
            ps.vel[rows[owner == k]] = v

    def diagnostics(self) -> dict[str, float]:
        out = {}
        for k, body in enumerate(self.bodies):
            label = body.options.body
            out[f"{label}_displacement"] = float(np.hypot(*body.displacement))
            out[f"{label}_speed"] = float(np.hypot(*body.velocity))
            out[f"{label}_force_x"] = float(self.last_force[k, 0])
            out[f"{label}_force_y"] = float(self.last_force[k, 1])
        return out

"""Time integrators that schemes share: the kick-drift-kick (velocity Verlet) step.

A scheme names the per-particle quantities it integrates as (state, rate) field pairs, e.g.
``("vel", "acc"), ("rho", "drho")``; the integrator keeps the half-step values in particle
fields of their own (``<state>_half``), because the neighbour search reorders every field in
place, so a temporary array would lose track of its particles.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation


class KickDriftKick:
    """Kick-drift-kick for ``pairs`` of (state, rate) particle fields; ``vel`` must be one.

    One step of length dt (s), with every rate evaluated at the start (from the last call of
    ``evaluate``)::

        q_half = q + dt/2 dq        (for every pair; vel_half drives the drift)
        x     += dt vel_half        (walls have vel = 0 and stay)
        q     += dt dq              (predicted q_{n+1}, for rates that read the state)
        neighbour list updated, evaluate()
        q      = q_half + dt/2 dq   (the closing kick, with the new rates)

    Second order in dt for rates that depend on position only; the predicted velocity makes
    the velocity-dependent (viscous) terms first order, as in Monaghan (2005), sec. 6.
    """

    def __init__(self, sim: Simulation, pairs: Sequence[tuple[str, str]]) -> None:
        if "vel" not in (state for state, _ in pairs):
            raise ValueError("KickDriftKick needs ('vel', <acceleration field>) among its pairs")
        ps = sim.particles
        self.sim = sim
        self._triples = []
        for state, rate in pairs:
            q = ps.fields[state]
            half = ps.add_field(f"{state}_half", q.shape[1:])
            self._triples.append((q, ps.fields[rate], half))
        self._vel_half = ps.fields["vel_half"]

    @staticmethod
    def fields(pairs: Sequence[tuple[str, str]]) -> tuple[str, ...]:
        """The half-step fields the integrator allocates for ``pairs`` (for Scheme.fields)."""
        return tuple(f"{state}_half" for state, _ in pairs)

    def step(self, dt: float, evaluate: Callable[[], None]) -> None:
        """Advance by dt (s); ``evaluate`` recomputes every rate field from the state."""
        half_dt = 0.5 * dt
        for q, dq, half in self._triples:
            np.multiply(dq, half_dt, out=half)
            half += q
        ps, nb = self.sim.particles, self.sim.neighbors
        ps.pos += dt * self._vel_half
        for q, dq, _ in self._triples:
            q += dt * dq
        nb.wrap(ps.pos)
        nb.update(ps)
        evaluate()
        for q, dq, half in self._triples:
            np.multiply(dq, half_dt, out=q)
            q += half

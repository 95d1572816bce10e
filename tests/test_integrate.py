"""The shared kick-drift-kick integrator (sphkit.sph.integrate) on problems with exact answers."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sphkit.api import ParticleSet
from sphkit.sph.integrate import KickDriftKick


class _ShuffleNeighbours:
    """Stands in for the neighbour list: reorders every field on update, as a rebuild does."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.updates = 0

    def wrap(self, pos: np.ndarray) -> None:
        pass

    def update(self, ps: ParticleSet) -> None:
        ps.reorder(self.rng.permutation(len(ps)))
        self.updates += 1


def _sim(n: int = 7) -> SimpleNamespace:
    rng = np.random.default_rng(1)
    ps = ParticleSet(rng.normal(size=(n, 2)), np.zeros(n, np.int8), np.zeros(n, np.int16),
                     np.ones(n), np.full(n, 1000.0))
    ps.vel[:] = rng.normal(size=(n, 2))
    ps.add_field("acc", (2,))
    ps.add_field("drho", ())
    return SimpleNamespace(particles=ps, neighbors=_ShuffleNeighbours())


def test_constant_acceleration_is_integrated_exactly_through_reorders() -> None:
    """x(t) = x0 + v0 t + g t^2 / 2 and rho(t) = rho0 + r t hold to round-off, row by row
    after every step reorders the particles (the half-step values must follow them)."""
    sim = _sim()
    ps = sim.particles
    g, rate = np.array([0.3, -9.81]), -2.5

    def evaluate() -> None:
        ps.acc[:] = g
        ps.drho[:] = rate

    evaluate()
    order = np.argsort(ps.id)
    x0, v0, rho0 = ps.pos[order].copy(), ps.vel[order].copy(), ps.rho[order].copy()
    kdk = KickDriftKick(sim, (("vel", "acc"), ("rho", "drho")))
    dt, n = 0.01, 50
    for _ in range(n):
        kdk.step(dt, evaluate)
    t = n * dt
    order = np.argsort(ps.id)
    assert sim.neighbors.updates == n
    np.testing.assert_allclose(ps.pos[order], x0 + v0 * t + 0.5 * g * t**2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ps.vel[order], v0 + g * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ps.rho[order], rho0 + rate * t, rtol=0, atol=1e-10)


def _oscillator_error(dt: float, t_end: float = 2.0) -> float:
    sim = _sim(3)
    ps = sim.particles
    omega2 = 4.0

    def evaluate() -> None:
        ps.acc[:] = -omega2 * ps.pos
        ps.drho[:] = 0.0

    ps.pos[:] = [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]
    ps.vel[:] = 0.0
    x0 = ps.pos[np.argsort(ps.id)].copy()
    evaluate()
    kdk = KickDriftKick(sim, (("vel", "acc"),))
    for _ in range(round(t_end / dt)):
        kdk.step(dt, evaluate)
    exact = x0 * np.cos(np.sqrt(omega2) * t_end)
    return float(np.abs(ps.pos[np.argsort(ps.id)] - exact).max())


def test_harmonic_oscillator_converges_at_second_order() -> None:
    """Velocity Verlet is second order: halving dt divides the position error by about 4."""
    errors = [_oscillator_error(dt) for dt in (0.02, 0.01, 0.005)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.1), (errors, orders)


def test_fields_and_errors() -> None:
    pairs = (("vel", "acc"), ("rho", "drho"))
    assert KickDriftKick.fields(pairs) == ("vel_half", "rho_half")
    sim = _sim()
    KickDriftKick(sim, pairs)
    assert {"vel_half", "rho_half"} <= set(sim.particles.fields)
    with pytest.raises(ValueError, match="vel"):
        KickDriftKick(_sim(), (("rho", "drho"),))

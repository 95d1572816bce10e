"""Compiled pair loops against the naive NumPy references in tests/naive.py."""

import numpy as np
import pytest
from naive import velocity_gradient as naive_gradient
from naive import wcsph_forces

from sphkit.api.particles import ParticleSet
from sphkit.engine.registry import get_registry
from sphkit.sph.kernel_ops import summation_loops, velocity_gradient_loop
from sphkit.sph.neighbors import NeighborList

REG = get_registry()
KERNELS = [REG.get("kernel", n) for n in REG.names("kernel")]


def jittered_lattice(n=24, dx=0.01, seed=0, walls=True):
    rng = np.random.default_rng(seed)
    g = (np.arange(n) + 0.5) * dx
    pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    pos += rng.uniform(-0.2, 0.2, pos.shape) * dx
    kind = np.zeros(len(pos), dtype=int)
    if walls:
        kind[pos[:, 1] < 3 * dx] = 1
    ps = ParticleSet(pos, kind, np.zeros(len(pos)), np.full(len(pos), 1000 * dx * dx),
                     1000 + rng.uniform(-5, 5, len(pos)))
    ps.vel[:] = rng.normal(size=(len(pos), 2)) * 0.1
    ps.vel[kind == 1] = 0.0
    ps.p[:] = rng.uniform(0, 100, len(pos))
    return ps


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_velocity_gradient_matches_naive(kernel):
    ps = jittered_lattice()
    h = 0.013
    nl = NeighborList(kernel.support * h, 0.002)
    nl.build(ps)
    vwall = np.random.default_rng(5).normal(size=ps.vel.shape)
    grad = np.zeros((len(ps), 4))
    shear = np.zeros(len(ps))
    rows = np.flatnonzero(ps.kind == 0)
    velocity_gradient_loop(kernel)(rows, ps.pos, ps.vel, vwall, ps.kind, ps.rho, ps.m, nl.start,
                                   nl.index, h, 0.0, 0.0, grad, shear)
    g_ref, s_ref = naive_gradient(kernel, ps.pos, ps.vel, vwall, ps.kind, ps.rho, ps.m, h)
    np.testing.assert_allclose(grad[rows], g_ref[rows], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(shear[rows], s_ref[rows], rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_velocity_gradient_of_a_shear_flow(kernel):
    """u = G y on a regular lattice with h = 1.5 dx (the reference paper's ratio): interior
    du/dy = G and shear rate = G within 1%, the lattice-sum consistency error of the
    uncorrected SPH gradient (2.6% for wendland_c2 at h = 1.3 dx, hence not that ratio)."""
    dx, n, G = 0.01, 30, 2.0
    g = (np.arange(n) + 0.5) * dx
    pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    ps = ParticleSet(pos, np.zeros(len(pos)), np.zeros(len(pos)), np.full(len(pos), 0.1),
                     np.full(len(pos), 1000.0))
    ps.vel[:, 0] = G * ps.pos[:, 1]
    h = 1.5 * dx
    nl = NeighborList(kernel.support * h, 0.0)
    nl.build(ps)
    grad = np.zeros((len(ps), 4))
    shear = np.zeros(len(ps))
    rows = np.arange(len(ps))
    velocity_gradient_loop(kernel)(rows, ps.pos, ps.vel, ps.vel, ps.kind, ps.rho, ps.m,
                                   nl.start, nl.index, h, 0.0, 0.0, grad, shear)
    inner = np.all((ps.pos > 4 * dx) & (ps.pos < (n - 4) * dx), axis=1)
    np.testing.assert_allclose(grad[inner, 1], G, rtol=1e-2)
    np.testing.assert_allclose(shear[inner], G, rtol=1e-2)
    np.testing.assert_allclose(grad[inner][:, [0, 2, 3]], 0.0, atol=1e-2 * G)


@pytest.mark.parametrize("form", ["renormalised", "renormalised_fluid"])
@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_renormalised_velocity_gradient_matches_naive(kernel, form):
    """The corrected strain-rate gradients against the NumPy reference (jittered lattice,
    walls with random velocities)."""
    ps = jittered_lattice()
    h = 0.013
    nl = NeighborList(kernel.support * h, 0.002)
    nl.build(ps)
    vwall = np.random.default_rng(5).normal(size=ps.vel.shape)
    grad = np.zeros((len(ps), 4))
    shear = np.zeros(len(ps))
    rows = np.flatnonzero(ps.kind == 0)
    velocity_gradient_loop(kernel, form)(rows, ps.pos, ps.vel, vwall, ps.kind, ps.rho, ps.m,
                                         nl.start, nl.index, h, 0.0, 0.0, grad, shear)
    g_ref, s_ref = naive_gradient(kernel, ps.pos, ps.vel, vwall, ps.kind, ps.rho, ps.m, h,
                                  form)
    np.testing.assert_allclose(grad[rows], g_ref[rows], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(shear[rows], s_ref[rows], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("form", ["renormalised", "renormalised_fluid"])
@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_renormalised_velocity_gradient_is_exact_for_a_linear_field(kernel, form):
    """u = U + A r on a jittered lattice with a wall block (y < 3 dx) and free edges (the
    support truncated on three sides): the renormalised gradient is A at every fluid
    particle to rounding. With "renormalised" the walls carry the linear field, with
    "renormalised_fluid" they carry random velocities, which it must ignore."""
    ps = jittered_lattice(walls=True)
    h = 0.013
    nl = NeighborList(kernel.support * h, 0.0)
    nl.build(ps)  # may reorder the particles: fields are set after it
    A = np.array([[0.3, 2.0], [-0.7, -0.3]])  # du/dx, du/dy; dv/dx, dv/dy (1/s)
    ps.vel[:] = np.array([0.1, -0.2]) + ps.pos @ A.T
    vwall = (ps.vel.copy() if form == "renormalised"
             else np.random.default_rng(2).normal(size=ps.vel.shape))
    grad = np.zeros((len(ps), 4))
    shear = np.zeros(len(ps))
    rows = np.flatnonzero(ps.kind == 0)
    velocity_gradient_loop(kernel, form)(rows, ps.pos, ps.vel, vwall, ps.kind, ps.rho, ps.m,
                                         nl.start, nl.index, h, 0.0, 0.0, grad, shear)
    np.testing.assert_allclose(grad[rows], np.broadcast_to(A.ravel(), (len(rows), 4)),
                               rtol=0, atol=1e-9 * np.abs(A).max())
    D01 = 0.5 * (A[0, 1] + A[1, 0])
    exact = np.sqrt(2 * (A[0, 0] ** 2 + A[1, 1] ** 2 + 2 * D01**2))
    np.testing.assert_allclose(shear[rows], exact, rtol=1e-9)


def test_standard_gradient_overestimates_a_lattice_shear_and_renormalised_does_not():
    """The cause of the channel flows' ~1 % floor: on the regular lattice at h = 1.3 dx the
    cubic spline's plain gradient of u = G y is G times 1.0105 (the lattice sum
    docs/scripts/channel_flows.py's lattice_gradient_factor computes) at every interior
    particle, whatever dx; the renormalised one is G to rounding."""
    kernel = REG.get("kernel", "cubic_spline")
    G = 2.0
    for dx in (0.01, 0.001):
        n = 30
        g = (np.arange(n) + 0.5) * dx
        pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
        ps = ParticleSet(pos, np.zeros(len(pos)), np.zeros(len(pos)),
                         np.full(len(pos), 1000 * dx * dx), np.full(len(pos), 1000.0))
        ps.vel[:, 0] = G * ps.pos[:, 1]
        h = 1.3 * dx
        nl = NeighborList(kernel.support * h, 0.0)
        nl.build(ps)
        rows = np.arange(len(ps))
        inner = np.all((ps.pos > 4 * dx) & (ps.pos < (n - 4) * dx), axis=1)
        out = {}
        for form in ("standard", "renormalised"):
            grad = np.zeros((len(ps), 4))
            shear = np.zeros(len(ps))
            velocity_gradient_loop(kernel, form)(rows, ps.pos, ps.vel, ps.vel, ps.kind,
                                                 ps.rho, ps.m, nl.start, nl.index, h, 0.0,
                                                 0.0, grad, shear)
            out[form] = shear[inner] / G
        np.testing.assert_allclose(out["standard"], 1.01054, rtol=2e-5)
        np.testing.assert_allclose(out["renormalised"], 1.0, rtol=1e-10)


def test_unknown_velocity_gradient_form_is_refused():
    kernel = REG.get("kernel", "cubic_spline")
    with pytest.raises(ValueError, match="renormalized"):
        velocity_gradient_loop(kernel, "renormalized")


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_density_summation_of_a_regular_lattice(kernel):
    """Interior of a lattice of m = rho0 dx^2, h = 1.5 dx: summation density within 1%."""
    dx, n = 0.01, 30
    g = (np.arange(n) + 0.5) * dx
    pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    ps = ParticleSet(pos, np.zeros(len(pos)), np.zeros(len(pos)),
                     np.full(len(pos), 1000 * dx * dx), np.full(len(pos), 1000.0))
    h = 1.5 * dx
    nl = NeighborList(kernel.support * h, 0.0)
    nl.build(ps)
    out = np.zeros(len(ps))
    summation_loops(kernel)(ps.pos, ps.m, nl.start, nl.index, h, 0.0, 0.0, out)
    inner = np.all((ps.pos > 4 * dx) & (ps.pos < (n - 4) * dx), axis=1)
    np.testing.assert_allclose(out[inner], 1000.0, rtol=1e-2)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("viscous, alpha, delta, cont", [
    (True, 0.0, 0.0, False), (False, 0.1, 0.1, False), (True, 0.05, 0.1, True)])
def test_wcsph_force_loop_matches_naive(kernel, viscous, alpha, delta, cont):
    from sphkit_plugins.schemes._wcsph_loops import force_loop

    ps = jittered_lattice(seed=3)
    h = 0.013
    nl = NeighborList(kernel.support * h, 0.003)
    nl.build(ps)
    rng = np.random.default_rng(9)
    vwall = rng.normal(size=ps.vel.shape)
    mu = rng.uniform(0.001, 0.01, len(ps))
    acc = np.zeros((len(ps), 2))
    drho = np.zeros(len(ps))
    loop = force_loop(kernel, viscous, alpha > 0, delta > 0, cont)
    material = (ps.pos[:, 0] > 0.12).astype(np.int16)  # two materials side by side
    loop(ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu, ps.kind, material, nl.start, nl.index,
         h, 0.0, 0.0, (0.1 * h) ** 2, alpha, 20.0, delta, 0.0, -9.81, acc, drho,
         np.zeros((1, 4)), np.ones(1))
    a_ref, d_ref = wcsph_forces(kernel, ps.pos, ps.vel, vwall, ps.rho, ps.p, ps.m, mu,
                                ps.kind, h, alpha, 20.0, delta, np.array([0.0, -9.81]),
                                viscous, cont, material)
    np.testing.assert_allclose(acc, a_ref, rtol=1e-9, atol=1e-9 * np.abs(a_ref).max())
    np.testing.assert_allclose(drho, d_ref, rtol=1e-9, atol=1e-9 * np.abs(d_ref).max())

"""The compiled loops of isph_three_step against the naive NumPy references in
tests/naive_isph.py, for every registered kernel, on a jittered lattice with a wall strip."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from naive_isph import (
    continuity,
    number_density,
    ppe_system,
    pressure_gradient,
    shepard_density,
    touches,
    viscous,
    wall_impact,
)

from sphkit.api.particles import ParticleSet
from sphkit.engine.registry import get_registry
from sphkit.sph.neighbors import NeighborList
from sphkit_plugins.schemes import _isph_loops as loops

REG = get_registry()
KERNELS = [REG.get("kernel", n) for n in REG.names("kernel")]
H = 0.013


def jittered(n=22, dx=0.01, seed=0):
    """A jittered n x n lattice, the bottom three rows walls, random state."""
    rng = np.random.default_rng(seed)
    g = (np.arange(n) + 0.5) * dx
    pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    pos += rng.uniform(-0.2, 0.2, pos.shape) * dx
    kind = np.zeros(len(pos), dtype=int)
    kind[pos[:, 1] < 3 * dx] = 1
    ps = ParticleSet(pos, kind, np.zeros(len(pos)), np.full(len(pos), 1000 * dx * dx),
                     1000 + rng.uniform(-5, 5, len(pos)))
    ps.vel[:] = rng.normal(size=(len(pos), 2)) * 0.1
    ps.vel[kind == 1] = 0.0
    ps.p[:] = rng.uniform(0, 100, len(pos))
    return ps


def built(kernel, seed=0):
    ps = jittered(seed=seed)
    nl = NeighborList(kernel.support * H, 0.003)
    nl.build(ps)
    return ps, nl


def close(a, b, rtol=1e-9):
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("physical, artificial", [(True, False), (False, True), (True, True)])
def test_viscous_loop(kernel, physical, artificial):
    ps, nl = built(kernel, 1)
    rng = np.random.default_rng(2)
    vwall = rng.normal(size=ps.vel.shape)
    mu = rng.uniform(0.001, 0.01, len(ps))
    rows = np.flatnonzero(ps.kind == 0)
    acc = np.zeros((len(ps), 2))
    eta2 = (0.1 * H) ** 2
    loops.viscous_loop(kernel, physical, artificial)(
        rows, ps.pos, ps.vel, vwall, ps.rho, ps.m, mu, ps.kind, nl.start, nl.index, H, 0.0,
        0.0, eta2, 0.1, 20.0, acc)
    ref = viscous(kernel, ps.pos, ps.vel, vwall, ps.rho, ps.m, mu, ps.kind, H, eta2, 0.1,
                  20.0, physical, artificial)
    close(acc[rows], ref[rows])


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_number_density_loop(kernel):
    ps, nl = built(kernel)
    n = len(ps)
    sigma, divr, nf = np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)
    loops.number_density_loop(kernel)(ps.pos, ps.rho, ps.m, ps.kind, nl.start, nl.index, H,
                                      0.0, 0.0, sigma, divr, nf)
    s_ref, d_ref, n_ref = number_density(kernel, ps.pos, ps.rho, ps.m, ps.kind, H)
    close(sigma, s_ref)
    close(divr, d_ref)
    np.testing.assert_array_equal(nf, n_ref)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_continuity_loop(kernel):
    ps, nl = built(kernel, 3)
    rows = np.flatnonzero(ps.kind == 0)
    drho = np.zeros(len(ps))
    loops.continuity_loop(kernel)(rows, ps.pos, ps.vel, ps.rho, ps.m, nl.start, nl.index, H,
                                  0.0, 0.0, drho)
    close(drho[rows], continuity(kernel, ps.pos, ps.vel, ps.rho, ps.m, H)[rows])


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_continuity_step_loop(kernel):
    """rho_t (1 + dt drho/dt) with the naive continuity of the step's mean velocity: fluid
    (u_t + u_{t+1}) / 2, bodies u_{t+1}, static walls 0; surface particles at m rho_scale."""
    ps, nl = built(kernel, 4)
    rng = np.random.default_rng(4)
    ps.kind[(ps.kind == 1) & (ps.pos[:, 0] > 0.12)] = 2  # part of the wall strip is a body
    ps.vel[ps.kind == 2] = (0.3, -0.1)
    vel_t = ps.vel + rng.normal(size=ps.vel.shape) * 0.05
    vel_t[ps.kind != 0] = ps.vel[ps.kind != 0]
    rho_t = ps.rho.copy()
    surface = np.zeros(len(ps), dtype=np.bool_)
    rows = np.flatnonzero(ps.kind == 0)
    surface[rows[::7]] = True
    dt, scale = 1e-3, 1.0 / 0.01**2
    rho = np.zeros(len(ps))
    loops.continuity_step_loop(kernel)(rows, ps.pos, ps.vel, vel_t, ps.kind, rho_t, ps.m,
                                       surface, scale, dt, nl.start, nl.index, H, 0.0, 0.0,
                                       rho)
    ubar = np.where((ps.kind == 0)[:, None], 0.5 * (ps.vel + vel_t), ps.vel)
    ubar[ps.kind == 1] = 0.0
    want = rho_t + dt * continuity(kernel, ps.pos, ubar, rho_t, ps.m, H)
    want[surface] = ps.m[surface] * scale
    close(rho[rows], want[rows])


def ppe_setup(ps, rng, alias=False):
    """Unknowns: fluid except a few Dirichlet 'surface' particles; walls extrapolation rows
    (or, with ``alias``, edge rows with the other walls copying an edge's unknown)."""
    n = len(ps)
    fluid = np.flatnonzero(ps.kind == 0)
    walls = np.flatnonzero(ps.kind == 1)
    fixed = rng.choice(fluid, size=len(fluid) // 6, replace=False)
    interior = np.setdiff1d(fluid, fixed)
    rowtype = np.zeros(n, dtype=np.int8)
    rowtype[interior] = loops.LAPLACE_ROW
    pfix = np.zeros(n)
    pfix[fixed] = rng.uniform(0, 50, len(fixed))
    col = np.full(n, -1, dtype=np.int64)
    if alias:
        edges = walls[ps.pos[walls, 1] > 0.02]
        rowtype[edges] = loops.LAPLACE_ROW
        rowpart = np.sort(np.concatenate([interior, edges]))
        col[rowpart] = np.arange(len(rowpart))
        dummies = np.setdiff1d(walls, edges)
        # each dummy takes the unknown of the edge particle nearest to it
        d = np.linalg.norm(ps.pos[dummies][:, None] - ps.pos[edges][None], axis=2)
        col[dummies] = col[edges[np.argmin(d, axis=1)]]
    else:
        rowtype[walls] = loops.EXTRAPOLATION_ROW
        rowpart = np.sort(np.concatenate([interior, walls]))
        col[rowpart] = np.arange(len(rowpart))
    src = rng.normal(size=n) * 1e3
    return rowpart, rowtype, col, pfix, src


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("alias", [False, True], ids=["extrapolated", "edges"])
def test_ppe_assembly(kernel, alias):
    from sphkit_plugins.schemes._isph_ppe import PressureSystem
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    ps, nl = built(kernel, 4)
    rng = np.random.default_rng(5)
    rowpart, rowtype, col, pfix, src = ppe_setup(ps, rng, alias)
    eta2 = (0.1 * H) ** 2
    system = PressureSystem(kernel, PPEOptions())
    system.assemble(rowpart, rowtype, col, pfix, src, ps.pos, ps.rho, ps.m, ps.kind,
                    nl.start, nl.index, H, 0.0, 0.0, eta2, 0.0, -9.81)
    A = system.matrix
    A_ref, b_ref = ppe_system(kernel, rowpart, rowtype, col, pfix, src, ps.pos, ps.rho, ps.m,
                              ps.kind, H, eta2, np.array([0.0, -9.81]))
    close(A.toarray(), A_ref)
    close(system.rhs, b_ref)
    close(system.diag, np.diag(A_ref))
    # the diagonal is stored first in every row (the Jacobi sweep relies on it)
    assert np.all(A.indices[A.indptr[:-1]] == np.arange(A.shape[0]))
    # no repeated column in a row (aliases merged)
    for r in range(A.shape[0]):
        cols = A.indices[A.indptr[r]:A.indptr[r + 1]]
        assert len(np.unique(cols)) == len(cols)


def test_ppe_laplace_rows_are_a_symmetric_m_matrix_for_equal_masses():
    """Fluid-only rows of equal masses: c_ab = c_ba, so the Laplace block is symmetric,
    diagonally dominant, with non-positive off-diagonals (CG applies)."""
    kernel = REG.get("kernel", "cubic_spline")
    from sphkit_plugins.schemes._isph_ppe import PressureSystem
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    ps, nl = built(kernel, 6)
    ps.kind[:] = 0
    ps.rho[:] = 1000.0
    n = len(ps)
    rng = np.random.default_rng(7)
    fixed = rng.choice(n, size=n // 8, replace=False)
    rowtype = np.full(n, loops.LAPLACE_ROW, dtype=np.int8)
    rowtype[fixed] = 0
    rowpart = np.setdiff1d(np.arange(n), fixed)
    col = np.full(n, -1, dtype=np.int64)
    col[rowpart] = np.arange(len(rowpart))
    system = PressureSystem(kernel, PPEOptions())
    system.assemble(rowpart, rowtype, col, np.zeros(n), np.zeros(n), ps.pos, ps.rho, ps.m,
                    ps.kind, nl.start, nl.index, H, 0.0, 0.0, (0.1 * H) ** 2, 0.0, 0.0)
    A = system.matrix.toarray()
    close(A, A.T, rtol=1e-12)
    off = A - np.diag(np.diag(A))
    assert off.max() <= 0.0
    assert np.all(np.diag(A) >= -off.sum(axis=1) - 1e-12)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
@pytest.mark.parametrize("form", ["symmetric", "mirror", "corrected", "fit"])
def test_pressure_gradient_loop(kernel, form):
    ps, nl = built(kernel, 8)
    rng = np.random.default_rng(9)
    n = len(ps)
    rows = np.flatnonzero(ps.kind == 0)
    surface = np.zeros(n, dtype=np.bool_)
    surface[rng.choice(rows, size=len(rows) // 5, replace=False)] = True
    fixed = surface.copy()
    fit = np.zeros(n, dtype=np.bool_)
    if form == "fit":
        fit[rows[rng.random(len(rows)) < 0.5]] = True
    out = np.zeros((n, 2))
    loops.pressure_gradient_loop(kernel)(
        rows, surface, form == "mirror", form == "corrected", fit, fixed, ps.pos, ps.rho,
        ps.p, ps.m, nl.start, nl.index, H, 0.0, 0.0, out)
    ref = pressure_gradient(kernel, ps.pos, ps.rho, ps.p, ps.m, surface, form == "mirror",
                            form == "corrected", fit, fixed, H)
    close(out[rows], ref[rows], rtol=1e-8)


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_gradient_forms_are_exact_for_a_linear_pressure_on_a_lattice(kernel):
    """A regular lattice with p linear: the corrected and the fitted gradient reproduce it
    to round-off everywhere (also on the cut-off edges of the block); the symmetric form
    does so in the interior to the lattice-sum error of the kernel (< 1%)."""
    dx, n, h = 0.01, 24, 0.015
    g = (np.arange(n) + 0.5) * dx
    pos = np.array(np.meshgrid(g, g, indexing="ij")).reshape(2, -1).T
    ps = ParticleSet(pos, np.zeros(len(pos)), np.zeros(len(pos)),
                     np.full(len(pos), 1000 * dx * dx), np.full(len(pos), 1000.0))
    G = np.array([300.0, -9810.0])
    ps.p[:] = 5e3 + ps.pos @ G
    nl = NeighborList(kernel.support * h, 0.0)
    nl.build(ps)
    rows = np.arange(len(ps))
    loop = loops.pressure_gradient_loop(kernel)
    none = np.zeros(len(ps), dtype=np.bool_)
    inner = np.all((ps.pos > 4 * dx) & (ps.pos < (n - 4) * dx), axis=1)
    for corrected, fit, where, tol in [(True, none, slice(None), 1e-9),
                                       (False, ~none, slice(None), 1e-9),
                                       (False, none, inner, 1e-2)]:
        out = np.zeros((len(ps), 2))
        loop(rows, none, False, corrected, fit, none, ps.pos, ps.rho, ps.p, ps.m, nl.start,
             nl.index, h, 0.0, 0.0, out)
        np.testing.assert_allclose(out[where] * 1000.0, np.broadcast_to(G, out[where].shape),
                                   rtol=tol, atol=tol * np.abs(G).max())


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_wall_impact_loop(kernel):
    ps, nl = built(kernel, 10)
    rng = np.random.default_rng(11)
    walls = np.flatnonzero(ps.kind == 1)
    normal = np.zeros((len(ps), 2))
    normal[:, 1] = -1.0
    out = np.zeros(len(ps))
    g = np.array([0.0, -9.81])
    ps.vel[:, 1] -= rng.uniform(0, 0.5, len(ps))  # some fluid approaching the wall
    loops.wall_impact_loop(kernel)(walls, ps.pos, ps.vel, ps.rho, ps.p, ps.kind, normal,
                                   nl.start, nl.index, H, 0.0, 0.0, g[0], g[1], 1e-3, out)
    ref = wall_impact(kernel, ps.pos, ps.vel, ps.rho, ps.p, ps.kind, normal, H, g, 1e-3,
                      walls)
    close(out[walls], ref[walls])
    assert out[walls].min() >= 0.0


@pytest.mark.parametrize("kernel", KERNELS, ids=lambda k: k.name)
def test_shepard_density_and_touches_loops(kernel):
    ps, nl = built(kernel, 12)
    rows = np.flatnonzero(ps.kind == 0)
    out = np.zeros(len(ps))
    loops.shepard_density_loop(kernel)(rows, ps.pos, ps.rho, ps.m, ps.kind, ps.material,
                                       nl.start, nl.index, H, 0.0, 0.0, out)
    close(out[rows], shepard_density(kernel, ps.pos, ps.rho, ps.m, ps.kind, H)[rows])
    flag = np.zeros(len(ps), dtype=np.bool_)
    flag[np.random.default_rng(13).choice(len(ps), 10, replace=False)] = True
    hit = np.zeros(len(ps), dtype=np.bool_)
    loops.touches_loop(kernel)(rows, flag, ps.pos, nl.start, nl.index, H, 0.0, 0.0, hit)
    np.testing.assert_array_equal(hit[rows], touches(kernel, ps.pos, flag, H)[rows])


def test_jacobi_solve_converges_to_the_direct_solution():
    """The paper's explicit iteration (39) on an assembled system reaches the sparse LU
    solution to its tolerance, and its reported residual is the true one."""
    kernel = REG.get("kernel", "cubic_spline")
    from sphkit_plugins.schemes._isph_ppe import PressureSystem
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    ps, nl = built(kernel, 14)
    rowpart, rowtype, col, pfix, src = ppe_setup(ps, np.random.default_rng(15))
    system = PressureSystem(kernel, PPEOptions())
    system.assemble(rowpart, rowtype, col, pfix, src, ps.pos, ps.rho, ps.m, ps.kind,
                    nl.start, nl.index, H, 0.0, 0.0, (0.1 * H) ** 2, 0.0, -9.81)
    A = system.matrix
    x = np.zeros(A.shape[0])
    it, res = loops.jacobi_solve(A.indptr, A.indices, A.data, system.diag, system.rhs, x,
                                 1e-10, 100000)
    true = np.linalg.norm(system.rhs - A @ x) / np.linalg.norm(system.rhs)
    assert res <= 1e-10 and abs(true - res) <= 1e-12 + 1e-6 * res
    exact = spla.spsolve(A.tocsc(), system.rhs)
    np.testing.assert_allclose(x, exact, rtol=0, atol=1e-6 * np.abs(exact).max())
    assert 0 < it < 100000

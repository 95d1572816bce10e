"""The aggregation multigrid of the PPE (sphkit/sph/solvers/amg.py): its pieces against their
definitions, and BiCGSTAB preconditioned by it on model problems with known solutions."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sphkit.sph.solvers import amg as _amg


def poisson(n: int) -> sp.csr_matrix:
    """The 5-point Laplacian (times h^2) on an n x n grid with Dirichlet walls."""
    t = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    eye = sp.identity(n)
    return sp.csr_matrix(sp.kron(eye, t) + sp.kron(t, eye))


def convection_diffusion(n: int, peclet: float) -> sp.csr_matrix:
    """Upwinded convection-diffusion on an n x n grid (a non-symmetric M-matrix): cell
    Peclet number ``peclet`` along x."""
    t = sp.diags([-1.0 - peclet, 2.0 + peclet, -1.0], [-1, 0, 1], shape=(n, n))
    d = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    eye = sp.identity(n)
    return sp.csr_matrix(sp.kron(eye, t) + sp.kron(d, eye))


def hierarchy(A):
    return _amg.build_hierarchy(A.indptr, A.indices, A.data, A.diagonal())


def test_pairing_treats_couplings_equal_to_rounding_as_ties():
    """The lattice's equal couplings perturbed in the last bits (as the same system at
    another length scale is) pair exactly as the exact ones: ties within the relative
    ``TIE`` go to the first neighbour in the row, not to the rounding."""
    A = poisson(20)
    rng = np.random.default_rng(3)
    B = A.copy()
    B.data = B.data * (1.0 + 4e-16 * rng.standard_normal(B.data.size))
    ptr, ind = A.indptr.astype(np.uint32), A.indices.astype(np.uint32)
    agg_a, nc_a = _amg._pairing(ptr, ind, A.data, A.diagonal())
    agg_b, nc_b = _amg._pairing(ptr, ind, B.data, B.diagonal())
    assert nc_a == nc_b and np.array_equal(agg_a, agg_b)
    # a coupling stronger by more than TIE still wins
    C = A.copy()
    off = [k for k in range(C.indptr[0], C.indptr[1]) if C.indices[k] != 0]
    last = C.indices[off[-1]]
    C.data[off[-1]] *= 1.0 + 1e3 * _amg.TIE
    agg_c, _ = _amg._pairing(ptr, ind, C.data, C.diagonal())
    assert agg_a[last] != agg_a[0] and agg_c[last] == agg_c[0]


def test_pairing_puts_every_unknown_in_one_aggregate_of_at_most_two():
    A = poisson(20)
    agg, nc = _amg._pairing(A.indptr.astype(np.uint32), A.indices.astype(np.uint32), A.data,
                            A.diagonal())
    sizes = np.bincount(agg, minlength=nc)
    assert agg.max() == nc - 1 and sizes.min() >= 1 and sizes.max() <= 2
    # on a connected grid greedy matching leaves few unknowns alone
    assert nc <= 0.6 * A.shape[0]
    # a pair is always two coupled unknowns
    for c in np.flatnonzero(sizes == 2)[:50]:
        i, j = np.flatnonzero(agg == c)
        assert A[i, j] != 0


def test_galerkin_product_equals_pt_a_p():
    rng = np.random.default_rng(3)
    A = convection_diffusion(15, 0.7)
    n = A.shape[0]
    agg = rng.integers(0, 40, size=n).astype(np.uint32)
    agg[:40] = np.arange(40)  # every aggregate used
    ptr, ind, val, diag = _amg._galerkin(A.indptr.astype(np.uint32),
                                         A.indices.astype(np.uint32), A.data, agg, 40)
    coarse = sp.csr_matrix((val, ind, ptr), shape=(40, 40)).toarray()
    P = sp.csr_matrix((np.ones(n), (np.arange(n), agg.astype(np.int64))), shape=(n, 40))
    expected = (P.T @ A @ P).toarray()
    np.testing.assert_allclose(coarse, expected, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(diag, np.diag(expected), rtol=1e-13)


def test_hierarchy_coarsens_by_about_four_per_level():
    h = hierarchy(poisson(96))
    sizes = h.sizes
    assert sizes[0] == 96 * 96 and sizes[-1] <= _amg.COARSEST
    ratios = np.array(sizes[:-1]) / np.array(sizes[1:])
    assert np.all(ratios > 2.5) and np.all(ratios < 4.5), sizes


@pytest.mark.parametrize("n", [32, 64, 128])
def test_poisson_converges_in_a_size_independent_number_of_iterations(n):
    """A smooth exact solution: the preconditioned solve meets the tolerance on the true
    residual, lands within what the tolerance allows of the exact discrete solution, and
    its iteration count stays bounded as the grid is refined (Jacobi-BiCGSTAB's grows like
    n); measured 9, 9, 8 iterations at n = 32, 64, 128 with the default W-cycle (a V-cycle
    with two sweeps: 6, 9, 11, growing); asserted at most 12."""
    A = poisson(n)
    x_grid = np.linspace(0, 1, n + 2)[1:-1]
    X, Y = np.meshgrid(x_grid, x_grid, indexing="ij")
    exact = (np.sin(np.pi * X) * np.sin(2 * np.pi * Y)).ravel() + 0.1 * X.ravel()
    b = A @ exact
    x = np.zeros_like(b)
    it, status = _amg.solve_amg(hierarchy(A), b, x, 1e-8, 200)
    res = np.linalg.norm(b - A @ x) / np.linalg.norm(b)
    assert status == 0 and res <= 1e-8
    # error <= condition number x residual; cond of this Laplacian ~ (2 n / pi)^2
    cond = (2 * n / np.pi) ** 2
    assert np.linalg.norm(x - exact) / np.linalg.norm(exact) <= cond * 1e-8
    assert it <= 12, it


def test_non_symmetric_matrix():
    A = convection_diffusion(60, 2.0)
    rng = np.random.default_rng(0)
    b = rng.standard_normal(A.shape[0])
    x = np.zeros_like(b)
    it, status = _amg.solve_amg(hierarchy(A), b, x, 1e-10, 200)
    ref = spla.spsolve(A.tocsc(), b)
    assert status == 0 and np.linalg.norm(b - A @ x) <= 1e-10 * np.linalg.norm(b)
    assert np.linalg.norm(x - ref) / np.linalg.norm(ref) <= 1e-6
    assert it <= 30, it  # 26 measured (14 with two smoothing sweeps)


def test_warm_start_at_the_solution_takes_no_iteration():
    A = poisson(30)
    b = A @ np.ones(A.shape[0])
    x = np.ones(A.shape[0])
    it, status = _amg.solve_amg(hierarchy(A), b, x, 1e-8, 50)
    assert (it, status) == (0, 0)
    np.testing.assert_array_equal(x, 1.0)


def test_small_matrix_is_one_exact_level():
    """Below COARSEST unknowns the hierarchy is the dense inverse alone: one V-cycle is an
    exact solve, so BiCGSTAB ends in its first half-step."""
    A = poisson(8)
    h = hierarchy(A)
    assert h.levels == 1
    b = np.arange(64, dtype=float)
    np.testing.assert_allclose(_amg.vcycle(h, b), spla.spsolve(A.tocsc(), b), rtol=1e-12)
    x = np.zeros(64)
    it, status = _amg.solve_amg(h, b, x, 1e-12, 10)
    assert it == 1 and status == 0


def _contraction(h, A, **cycle):
    """Error reduction per cycle of the stand-alone iteration x <- x + M^-1 (b - A x)."""
    rng = np.random.default_rng(1)
    exact = rng.standard_normal(A.shape[0])
    b = A @ exact
    x = np.zeros_like(b)
    errs = []
    for _ in range(8):
        x = x + _amg.vcycle(h, b - A @ x, **cycle)
        errs.append(np.linalg.norm(x - exact))
    return (errs[-1] / errs[2]) ** (1 / 5)


def test_cycle_is_a_convergent_iteration():
    """As a stand-alone iteration the default cycle (W, one sweep) contracts the error on
    the Poisson problem (measured 0.37 per cycle; asserted below 0.45), which a
    preconditioner that is wrong somewhere (a transposed restriction, a sign) would not; and
    the W-cycle's second coarse solve helps: with two sweeps, W contracts by 0.22 a cycle
    and V by 0.50 (asserted: W below 0.3, V above it)."""
    A = poisson(64)
    h = hierarchy(A)
    assert _contraction(h, A) < 0.45
    w2 = _contraction(h, A, gamma=2, post=2)
    v2 = _contraction(h, A, gamma=1, post=2)
    assert w2 < 0.3 < v2, (w2, v2)


def test_pressure_system_escalates_to_two_sweeps_where_one_stalls():
    """One backward Gauss-Seidel sweep stalls on strongly convective matrices (cell Peclet
    10: the W-cycle with one sweep reaches the 300-iteration cap); the PPE system then
    restarts the solve with two sweeps, keeps them, and meets the tolerance. A Poisson
    matrix keeps one sweep."""
    from sphkit_plugins.kernels.cubic_spline import CubicSpline
    from sphkit_plugins.schemes._isph_ppe import ESCALATE_AFTER, PressureSystem
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    for A, sweeps in ((poisson(40), 1), (convection_diffusion(60, 10.0), 2)):
        system = PressureSystem(CubicSpline, PPEOptions(tolerance=1e-8))
        system.matrix, system.diag = A, A.diagonal()
        system.rhs = np.random.default_rng(2).standard_normal(A.shape[0])
        x = np.zeros(A.shape[0])
        res = system.solve(x)
        assert res.converged and res.residual <= 1e-8
        assert system.sweeps == sweeps
        assert np.linalg.norm(system.rhs - A @ x) <= 1e-8 * np.linalg.norm(system.rhs)
        if sweeps == 2:
            assert res.iterations > ESCALATE_AFTER  # the abandoned attempt is counted


def test_remap_follows_particles_and_places_new_unknowns_by_their_strongest_coupling():
    """Aggregates kept per particle id follow the particles through a renumbering; an
    unknown that was not in the old system joins the aggregate of its most negatively
    coupled neighbour."""
    A = poisson(20)
    hier = hierarchy(A)
    n = A.shape[0]
    assert hier.levels >= 2
    ids = np.arange(100, 100 + n)
    table = np.full(ids.max() + 1, -1, dtype=np.int64)
    table[ids] = hier.agg[:n]
    perm = np.random.default_rng(0).permutation(n)
    B = sp.csr_matrix(A[perm][:, perm])
    agg, new = _amg._remap(table, ids[perm], B.indptr.view(np.uint32),
                           B.indices.view(np.uint32), B.data)
    assert new == 0
    np.testing.assert_array_equal(agg, hier.agg[:n][perm])
    # unknown 0 is new; its strongest coupling is to an unknown j of another aggregate
    old = hier.agg[:n][perm]
    j = int(np.flatnonzero((old != old[0]) & (old != 0))[0])
    ids2 = ids[perm].copy()
    ids2[0] = ids.max() + 50
    C = B.tolil()
    C[0, j] = C[j, 0] = -3.0
    C = sp.csr_matrix(C)
    C.sort_indices()
    agg, new = _amg._remap(table, ids2, C.indptr.view(np.uint32), C.indices.view(np.uint32),
                           C.data)
    assert new == 1 and agg[0] == old[j]
    np.testing.assert_array_equal(agg[1:], old[1:])


def test_reused_coarse_levels_under_a_changed_matrix_still_converge():
    """The coarse levels of one matrix under the finest level of another (the Poisson
    matrix with coefficients varied by up to 30%): the solve still meets the tolerance on
    the new matrix's true residual, in at most 3 iterations more than a fresh hierarchy."""
    A = poisson(48)
    n = A.shape[0]
    rng = np.random.default_rng(1)
    scale = sp.diags(1.0 + 0.3 * rng.random(n))
    B = sp.csr_matrix(scale @ A @ scale)
    B.sort_indices()
    b = B @ rng.standard_normal(n)
    base = hierarchy(A)
    reused = _amg.reuse_hierarchy(base, B.indptr, B.indices, B.data, B.diagonal(),
                                  base.agg[:n])
    x = np.zeros(n)
    it_reused, status = _amg.solve_amg(reused, b, x, 1e-8, 200)
    assert status == 0 and np.linalg.norm(b - B @ x) <= 1e-8 * np.linalg.norm(b)
    x = np.zeros(n)
    it_fresh, _ = _amg.solve_amg(hierarchy(B), b, x, 1e-8, 200)
    print(f"\niterations: fresh {it_fresh}, reused coarse levels {it_reused}")
    assert it_reused <= it_fresh + 3

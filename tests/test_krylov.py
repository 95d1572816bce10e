"""The compiled Jacobi-preconditioned BiCGSTAB (sphkit/sph/solvers/krylov.py) on systems with
known solutions."""

import numpy as np
import scipy.sparse as sp

from sphkit.sph.solvers.krylov import bicgstab_jacobi


def convection_diffusion(m: int, peclet: float) -> sp.csr_matrix:
    """5-point -Laplacian plus a central first-order x-derivative on an m x m grid with
    Dirichlet walls: non-symmetric for peclet > 0, non-singular, diagonally dominant for
    peclet < 2 (cell Peclet number)."""
    one = np.ones(m)
    d2 = sp.diags([-one[:-1], 2 * one, -one[:-1]], [-1, 0, 1])
    d1 = sp.diags([-one[:-1], one[:-1]], [-1, 1]) * (peclet / 2)
    eye = sp.identity(m)
    return (sp.kron(eye, d2) + sp.kron(d2, eye) + sp.kron(eye, d1)).tocsr()


def solve(A, b, x0, tol, maxiter):
    A = A.tocsr()
    x = x0.copy()
    it, status = bicgstab_jacobi(A.indptr.astype(np.uint32), A.indices.astype(np.uint32),
                                 A.data, A.diagonal(), b, x, tol, maxiter)
    return x, it, status


def test_recovers_a_known_solution_of_a_non_symmetric_system():
    A = convection_diffusion(30, peclet=1.0)
    rng = np.random.default_rng(1)
    exact = rng.standard_normal(A.shape[0])
    b = A @ exact
    x, it, status = solve(A, b, np.zeros_like(b), 1e-10, 2000)
    assert status == 0 and 0 < it < 2000
    # the stopping test is on the recursive residual; the true one agrees closely
    assert np.linalg.norm(b - A @ x) <= 2e-10 * np.linalg.norm(b)
    assert np.linalg.norm(x - exact) / np.linalg.norm(exact) < 1e-7


def test_warm_start_at_the_solution_takes_no_iteration():
    A = convection_diffusion(10, peclet=0.5)
    exact = np.linspace(1.0, 2.0, A.shape[0])
    x, it, status = solve(A, A @ exact, exact, 1e-8, 100)
    assert (it, status) == (0, 0)
    np.testing.assert_array_equal(x, exact)


def test_iteration_cap_is_reported():
    A = convection_diffusion(30, peclet=1.0)
    b = np.ones(A.shape[0])
    x, it, status = solve(A, b, np.zeros_like(b), 1e-14, 3)
    assert (it, status) == (3, 1)
    assert np.linalg.norm(b - A @ x) > 1e-14 * np.linalg.norm(b)


def test_residual_norm_matches_numpy():
    """The true residual that every PPE solve reports, ||b - A x||, against NumPy's."""
    from sphkit.sph.solvers.krylov import residual_norm

    A = convection_diffusion(12, peclet=1.5)
    rng = np.random.default_rng(3)
    b, x = rng.standard_normal(A.shape[0]), rng.standard_normal(A.shape[0])
    got = residual_norm(A.indptr.astype(np.uint32), A.indices.astype(np.uint32), A.data, b, x)
    np.testing.assert_allclose(got, np.linalg.norm(b - A @ x), rtol=1e-13)

"""BiCGSTAB on a CSR matrix, compiled whole with numba, preconditioned by the inverse
diagonal (Jacobi) or by one cycle of the aggregation multigrid (sphkit/sph/solvers/amg.py).

scipy's ``bicgstab`` runs its iteration in Python: for the PPE of a 12k-particle dam break
(10k unknowns, 26 non-zeros a row) about half of its time went to interpreter and
LinearOperator overhead around single-threaded matrix-vector products. Here the iteration is
one compiled function whose vector updates are fused into a few loops (the dot
products they need are reduced in the same pass). It runs on one thread. A version with
every vector update, product and the finest level's Gauss-Seidel sweeps split over four
fixed row blocks (block Jacobi between them) was measured on the 12k-particle dam break with
numba's OpenMP layer (sphkit/sph/jit.py): idle, its solve took 8.2-9.7 ms a step against
9.8-12.0 ms; with a second process keeping one core busy, 55-57 ms against 10.0-10.4 ms,
because a solve holds about a hundred parallel regions of tens of microseconds, and each
waits for a thread that the other process has taken. Under workqueue the two-
thread product was no faster than the serial one (measured, 10k unknowns). Indices are read
as unsigned integers: numba guards every access by a signed index against negative values,
which made the product 2-3x slower (300 us against 135 us; scipy's takes 200 us). The
algorithm is van der Vorst's (1992) BiCGSTAB with right preconditioning: the residual it
tracks is that of the original system, so the stopping test ``||r|| <= tol ||b||`` means
what scipy's does.
"""

from __future__ import annotations

import math

import numpy as np

from sphkit.sph.jit import jit
from sphkit.sph.solvers.amg import _vcycle

#: preconditioners of :func:`bicgstab`
JACOBI, MULTIGRID = 0, 1


@jit
def _spmv(indptr, indices, data, x, out):
    n = out.shape[0]
    for i in range(n):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += data[k] * x[indices[k]]
        out[i] = s


@jit
def residual_norm(indptr, indices, data, b, x):
    """||b - A x|| for the CSR matrix A (one serial pass, no temporary)."""
    s2 = 0.0
    for i in range(b.shape[0]):
        s = b[i]
        for k in range(indptr[i], indptr[i + 1]):
            s -= data[k] * x[indices[k]]
        s2 += s * s
    return math.sqrt(s2)


@jit
def _dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@jit
def _precondition(mode, dinv, fptr, find, fval, row_off, ptr_off, nnz_off, hptr, hind, hval,
                  agg, cinv, omega, pre, post, gamma, r, z, bb, xx, keep):
    """z = M^-1 r: the inverse diagonal ``dinv`` (JACOBI) or one multigrid cycle (MULTIGRID)."""
    if mode == MULTIGRID:
        _vcycle(fptr, find, fval, row_off, ptr_off, nnz_off, hptr, hind, hval, dinv, agg,
                cinv, omega, r, z, bb, xx, keep, pre, post, gamma)
    else:
        for i in range(r.shape[0]):
            z[i] = dinv[i] * r[i]


@jit
def _direction(p, r, v, beta, omega):
    """p = r + beta (p - omega v)."""
    for i in range(p.shape[0]):
        p[i] = r[i] + beta * (p[i] - omega * v[i])


@jit
def _half_step(s, r, v, alpha):
    """s = r - alpha v; returns ||s||^2."""
    ss = 0.0
    for i in range(s.shape[0]):
        si = r[i] - alpha * v[i]
        s[i] = si
        ss += si * si
    return ss


@jit
def _ts_tt(t, s):
    ts = 0.0
    tt = 0.0
    for i in range(t.shape[0]):
        ts += t[i] * s[i]
        tt += t[i] * t[i]
    return ts, tt


@jit
def _update(x, r, r0, phat, shat, s, t, alpha, omega):
    """x += alpha phat + omega shat; r = s - omega t; returns (||r||^2, (r0, r))."""
    rr = 0.0
    rho = 0.0
    for i in range(x.shape[0]):
        x[i] += alpha * phat[i] + omega * shat[i]
        ri = s[i] - omega * t[i]
        r[i] = ri
        rr += ri * ri
        rho += r0[i] * ri
    return rr, rho


@jit
def _axpy_half(x, alpha, phat):
    for i in range(x.shape[0]):
        x[i] += alpha * phat[i]


@jit
def bicgstab(indptr, indices, data, b, x, tol, maxiter, mode, dinv, row_off, ptr_off,
             nnz_off, hptr, hind, hval, agg, cinv, omega, pre, post, gamma):
    """Solve A x = b in place on ``x`` (the initial guess on entry) to the relative residual
    ``tol`` (of ||b||), right-preconditioned by ``mode``: JACOBI (``dinv``, the inverse
    diagonal; the hierarchy arguments are unused) or MULTIGRID (one cycle, V or W by
    ``gamma``, of the hierarchy whose level 0 is A: see _amg.Hierarchy; ``dinv`` is its
    per-level inverse diagonal). Returns (iterations, status): status 0 converged, 1
    iteration cap reached, 2 breakdown (rho or omega vanished)."""
    n = b.shape[0]
    total = row_off[row_off.shape[0] - 1]
    bb = np.empty(total)
    xx = np.empty(total)
    keep = np.empty(total)
    r = np.empty(n)
    _spmv(indptr, indices, data, x, r)
    for i in range(n):
        r[i] = b[i] - r[i]
    bnorm = math.sqrt(_dot(b, b))
    target2 = (tol * bnorm) ** 2
    rr = _dot(r, r)
    if rr <= target2:
        return 0, 0
    r0 = r.copy()
    p = np.zeros(n)
    v = np.zeros(n)
    s = np.empty(n)
    t = np.empty(n)
    phat = np.empty(n)
    shat = np.empty(n)
    rho_old = 1.0
    alpha = 1.0
    w = 1.0  # BiCGSTAB's omega
    rho = rr  # (r0, r) with r0 = r
    for it in range(1, maxiter + 1):
        if rho == 0.0 or w == 0.0:
            return it - 1, 2
        beta = (rho / rho_old) * (alpha / w)
        _direction(p, r, v, beta, w)
        _precondition(mode, dinv, indptr, indices, data, row_off, ptr_off, nnz_off, hptr,
                      hind, hval, agg, cinv, omega, pre, post, gamma, p, phat, bb, xx,
                      keep)
        _spmv(indptr, indices, data, phat, v)
        r0v = _dot(r0, v)
        if r0v == 0.0:
            return it - 1, 2
        alpha = rho / r0v
        ss = _half_step(s, r, v, alpha)
        if ss <= target2:
            _axpy_half(x, alpha, phat)
            return it, 0
        _precondition(mode, dinv, indptr, indices, data, row_off, ptr_off, nnz_off, hptr,
                      hind, hval, agg, cinv, omega, pre, post, gamma, s, shat, bb, xx,
                      keep)
        _spmv(indptr, indices, data, shat, t)
        ts, tt = _ts_tt(t, s)
        w = ts / tt if tt > 0.0 else 0.0
        rho_old = rho
        rr, rho = _update(x, r, r0, phat, shat, s, t, alpha, w)
        if rr <= target2:
            return it, 0
    return maxiter, 1


@jit
def bicgstab_jacobi(indptr, indices, data, diag, b, x, tol, maxiter):
    """:func:`bicgstab` preconditioned by ``diag`` (all ones: none); zeros on the diagonal
    are taken as ones."""
    n = b.shape[0]
    dinv = np.empty(n)
    for i in range(n):
        dinv[i] = 1.0 / diag[i] if diag[i] != 0.0 else 1.0
    row_off = np.array([0, n], dtype=np.int64)
    offsets = np.zeros(2, dtype=np.int64)
    noidx = np.zeros(0, dtype=np.uint32)
    return bicgstab(indptr, indices, data, b, x, tol, maxiter, JACOBI, dinv, row_off, offsets,
                    offsets, noidx, noidx, np.zeros(0), noidx, np.zeros((0, 0)), 1.0, 0, 0, 1)

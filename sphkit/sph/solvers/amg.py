"""Aggregation multigrid preconditioner for the PPE, compiled with numba.

Why: with the Jacobi preconditioner BiCGSTAB needs 90-170 iterations per step on the
10k-unknown PPE of the 12k-particle dam break, because the diagonal does nothing for the
smooth (long-wave) part of the error, and the warm start helps little: the previous step's
pressure leaves a residual of 0.5-0.9 ||b|| (the particle-scale part of the pressure changes
every step). A multigrid cycle removes smooth and rough error alike, so the iteration count
no longer grows with the resolution.

The matrix changes every step, so the hierarchy is rebuilt often (every solve, or every few
solves with its coarse levels reused in between: :func:`reuse_hierarchy`). Its setup must
therefore cost a few matrix-vector products, not the ~100 ms of a smoothed-aggregation setup
(pyamg, measured). It is therefore the plain (unsmoothed) aggregation of Notay (2010,
Electron. Trans. Numer. Anal. 37:123-146; "Aggregation-based algebraic multigrid"): each
level pairs every unknown with its most strongly coupled unpaired neighbour, twice, so that
aggregates hold about four unknowns; the coarse matrix is the Galerkin product P^T A P with
the piecewise-constant prolongation P (a sum over aggregates, one pass over the non-zeros);
the coarsest level (at most ``COARSEST`` unknowns) is solved by a dense inverse.

The cycle is a W-cycle: the coarse problem of each level above the two coarsest is solved
by two cycles of the level below, the second on the residual of the first. Its coarse
correction is scaled by ``OVERCORRECTION`` (a piecewise-constant prolongation under-corrects
the smooth error) and followed by one backward Gauss-Seidel sweep, with no sweep before it
(the residual of x = 0 is the right-hand side itself, so restricting it costs no product).
Measured with benchmarks/bench_amg_cycles.py (six PPEs of the 12k dam break, 9.9k
unknowns, tolerance 1e-4, the same hierarchy): the W-cycle with one sweep takes 3.5
iterations and 3.6 ms a solve, with two sweeps 3.0 iterations and 4.2 ms, and the V-cycle
with two sweeps (the former default) 4.5 iterations and 5.4 ms.
On the Poisson model problem the W-cycle's iterations stay flat under refinement (9, 9, 8,
8 at 32^2 to 256^2 unknowns, against 6, 9, 11, 13 for the V-cycle with two sweeps;
tests/test_amg.py). One sweep is not
robust: on upwinded convection-diffusion at cell Peclet 10 the W-cycle with one sweep
stalls (300 iterations) where two take 27, so :class:`PressureSystem` restarts a solve that
one sweep has not finished in ``ESCALATE_AFTER`` iterations with two, and keeps two.
Over-correction factors 1.4-1.8 are alike within the spread (1.6 the fewest iterations),
1.0 doubles the iterations of the V-cycle. The cycle loops over levels instead of
recursing (see :func:`_vcycle`).

The matrix need not be symmetric: the pairing reads each row's own couplings, and the outer
BiCGSTAB (sphkit/sph/solvers/krylov.py; right-preconditioned, so its residual is that of the
original system) does not need a symmetric preconditioner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphkit.sph.jit import jit

#: a level with at most this many unknowns is solved exactly (dense inverse)
COARSEST = 150
#: scale of the coarse-grid correction in the V-cycle
OVERCORRECTION = 1.6
#: Gauss-Seidel sweeps before (0 or 1) and after the coarse correction
PRE_SWEEPS = 0
POST_SWEEPS = 1
#: cycle: 1 V, 2 W
GAMMA = 2
#: most levels of a hierarchy
MAX_LEVELS = 12
#: relative margin by which a coupling must be stronger than the strongest so far to take
#: the pairing: couplings within it are ties, won by the first in the row. The strengths
#: a_ij / a_ii are scale-free, but on a lattice many are equal up to rounding, and a strict
#: comparison broke those ties by the last bit, so the same system at 1e-4 and 1000 times
#: the size (equal to 1e-15) was aggregated differently (tests/test_isph_scale.py)
TIE = 1e-9


@jit
def _pairing(indptr, indices, data, diag):
    """Pair each unknown with its unpaired neighbour of the most negative coupling relative to
    the diagonal (a_ij / a_ii, row i's own entries; couplings within a relative ``TIE`` of
    each other count as equal and the first in the row wins); an unknown with no negative
    coupling to an unpaired neighbour stays alone. Returns (aggregate of each unknown
    (uint32), aggregates)."""
    n = indptr.shape[0] - 1
    paired = np.zeros(n, dtype=np.bool_)
    agg = np.empty(n, dtype=np.uint32)
    nc = 0
    for i in range(n):
        if paired[i]:
            continue
        best = n
        strongest = 0.0
        scale = 1.0 / diag[i] if diag[i] != 0.0 else 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if paired[j] or j == i:
                continue
            c = data[k] * scale
            if c < strongest * (1.0 + TIE):
                strongest = c
                best = j
        paired[i] = True
        agg[i] = nc
        if best < n:
            paired[best] = True
            agg[best] = nc
        nc += 1
    return agg, nc


@jit
def _galerkin(indptr, indices, data, agg, nc):
    """P^T A P for the piecewise-constant prolongation of ``agg``: entry (I, J) is the sum of
    a_ij over i in aggregate I and j in aggregate J. Returns the coarse CSR arrays (uint32
    indices) and its diagonal."""
    n = indptr.shape[0] - 1
    # fine rows grouped by aggregate (counting sort)
    first = np.zeros(nc + 1, dtype=np.int64)
    for i in range(n):
        first[agg[i] + 1] += 1
    for c in range(nc):
        first[c + 1] += first[c]
    fill = first[:-1].copy()
    rows = np.empty(n, dtype=np.uint32)
    for i in range(n):
        a = agg[i]
        rows[fill[a]] = i
        fill[a] += 1
    cptr = np.zeros(nc + 1, dtype=np.uint32)
    cind = np.empty(indptr[n], dtype=np.uint32)
    cval = np.empty(indptr[n])
    slot = np.full(nc, -1, dtype=np.int64)
    cdiag = np.zeros(nc)
    pos = 0
    for c in range(nc):
        row0 = pos
        for q in range(first[c], first[c + 1]):
            i = rows[q]
            for k in range(indptr[i], indptr[i + 1]):
                col = agg[indices[k]]
                s = slot[col]
                if s < row0:
                    slot[col] = pos
                    cind[pos] = col
                    cval[pos] = data[k]
                    pos += 1
                else:
                    cval[s] += data[k]
        cptr[c + 1] = pos
        for k in range(row0, pos):
            if cind[k] == c:
                cdiag[c] = cval[k]
    return cptr, cind[:pos].copy(), cval[:pos].copy(), cdiag


@jit
def _compose(agg1, agg2):
    out = np.empty(agg1.shape[0], dtype=np.uint32)
    for i in range(agg1.shape[0]):
        out[i] = agg2[agg1[i]]
    return out


@dataclass
class Hierarchy:
    """The levels of an aggregation hierarchy. Level 0 is the matrix itself (``fine_*``, its
    CSR arrays, not copied); the coarse levels are concatenated: level l's rows are
    ``row_off[l]:row_off[l+1]`` of every per-row array (level 0 included), and for l >= 1
    its CSR row pointers are ``indptr[ptr_off[l]:ptr_off[l] + n_l + 1]`` (local to the
    level's non-zeros, which start at ``nnz_off[l]``); ``agg`` maps level l's rows to level
    l+1's (levels 0..L-2) and ``coarse_inverse`` is the dense inverse of the last level.
    Index arrays are uint32 (see _krylov.py for why unsigned)."""

    fine_indptr: np.ndarray
    fine_indices: np.ndarray
    fine_data: np.ndarray
    row_off: np.ndarray
    ptr_off: np.ndarray
    nnz_off: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    dinv: np.ndarray
    agg: np.ndarray
    coarse_inverse: np.ndarray

    @property
    def levels(self) -> int:
        return len(self.row_off) - 1

    @property
    def sizes(self) -> list[int]:
        return [int(b - a) for a, b in zip(self.row_off[:-1], self.row_off[1:], strict=True)]


def coarse_inverse(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, m: int
                   ) -> np.ndarray:
    """The dense inverse (pseudo-inverse if singular) of an m x m CSR matrix: the last
    level's direct solve. The one place it is computed, so a hierarchy restored from its
    coarse levels (a continued run) gets the very bits its build did."""
    dense = np.zeros((m, m))
    rows = np.repeat(np.arange(m), np.diff(indptr.astype(np.int64)))
    np.add.at(dense, (rows, indices.astype(np.int64)), data)
    try:
        return np.linalg.inv(dense)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(dense)


def last_level_inverse(h: Hierarchy) -> np.ndarray:
    """:func:`coarse_inverse` of the last level of ``h`` (it has at least two levels)."""
    lv = h.levels - 1
    m = int(h.row_off[lv + 1] - h.row_off[lv])
    p0 = int(h.ptr_off[lv])
    ptr = h.indptr[p0:p0 + m + 1]
    n0 = int(h.nnz_off[lv])
    nnz = int(ptr[-1])
    return coarse_inverse(ptr, h.indices[n0:n0 + nnz], h.data[n0:n0 + nnz], m)


def build_hierarchy(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                    diag: np.ndarray, coarsest: int = COARSEST,
                    max_levels: int = MAX_LEVELS) -> Hierarchy:
    """Aggregation hierarchy of the CSR matrix (indices of any integer type below 2^32);
    ``diag`` its diagonal. Levels are added until one has at most ``coarsest`` unknowns,
    coarsening stalls (fewer than 1.5 unknowns per aggregate), or ``max_levels`` is
    reached."""
    ptr = _unsigned(indptr)
    ind = _unsigned(indices)
    val = np.ascontiguousarray(data, dtype=np.float64)
    d = np.ascontiguousarray(diag, dtype=np.float64)
    levels = [(ptr, ind, val, d)]
    aggs = []
    while len(levels) < max_levels and len(levels[-1][3]) > coarsest:
        p, i_, v, dg = levels[-1]
        n = len(dg)
        a1, n1 = _pairing(p, i_, v, dg)
        p1, i1, v1, d1 = _galerkin(p, i_, v, a1, n1)
        a2, n2 = _pairing(p1, i1, v1, d1)
        if n2 > n / 1.5:
            break
        aggs.append(_compose(a1, a2))
        levels.append(_galerkin(p1, i1, v1, a2, n2))
    sizes = [len(lv[3]) for lv in levels]
    row_off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    # coarse CSR arrays: level l >= 1 at ptr_off[l], nnz_off[l] (entry 0 unused)
    ptr_off = np.concatenate([[0, 0], np.cumsum([s + 1 for s in sizes[1:]])]).astype(np.int64)
    nnz_off = np.concatenate([[0, 0], np.cumsum([len(lv[1]) for lv in levels[1:]])]
                             ).astype(np.int64)
    dg_all = np.concatenate([lv[3] for lv in levels])
    dinv = _inverse_diagonal(dg_all)
    last = levels[-1]
    cinv = coarse_inverse(last[0], last[1], last[2], sizes[-1])
    agg = np.concatenate(aggs) if aggs else np.zeros(0, dtype=np.uint32)
    coarse = levels[1:] or [(np.zeros(0, np.uint32), np.zeros(0, np.uint32), np.zeros(0))]
    return Hierarchy(ptr, ind, val, row_off, ptr_off, nnz_off,
                     np.concatenate([lv[0] for lv in coarse]),
                     np.concatenate([lv[1] for lv in coarse]),
                     np.concatenate([lv[2] for lv in coarse]), dinv, agg, cinv)


@jit
def _remap(agg_by_id, ids, indptr, indices, data):
    """Aggregates of the unknowns owned by particles ``ids`` from a per-particle-id table
    (-1: the particle was not an unknown then); an unknown new to the system joins the
    aggregate of its most negatively coupled neighbour that has one (aggregate 0 if none).
    Returns (aggregates (uint32), number of unknowns new to the system)."""
    n = ids.shape[0]
    out = np.empty(n, dtype=np.int64)
    for u in range(n):
        q = ids[u]
        out[u] = agg_by_id[q] if q < agg_by_id.shape[0] else -1
    new = 0
    for u in range(n):
        if out[u] >= 0:
            continue
        new += 1
        best = -1
        strongest = 0.0
        for k in range(indptr[u], indptr[u + 1]):
            j = indices[k]
            if j != u and out[j] >= 0 and data[k] < strongest:
                strongest = data[k]
                best = out[j]
        out[u] = best if best >= 0 else 0
    return out.astype(np.uint32), new


def reuse_hierarchy(base: Hierarchy, indptr: np.ndarray, indices: np.ndarray,
                    data: np.ndarray, diag: np.ndarray, agg0: np.ndarray) -> Hierarchy:
    """``base``'s coarse levels under a new finest level: the CSR matrix given (not copied),
    its diagonal ``diag``, and ``agg0``, the level-1 aggregate of each of its unknowns
    (e.g. from :func:`_remap`). ``base`` must have at least two levels."""
    n_old = int(base.row_off[1])
    row_off = base.row_off.copy()
    row_off[1:] += len(diag) - n_old
    return Hierarchy(_unsigned(indptr), _unsigned(indices),
                     np.ascontiguousarray(data, dtype=np.float64), row_off, base.ptr_off,
                     base.nnz_off, base.indptr, base.indices, base.data,
                     np.concatenate([_inverse_diagonal(diag), base.dinv[n_old:]]),
                     np.concatenate([agg0, base.agg[n_old:]]), base.coarse_inverse)


def _inverse_diagonal(d: np.ndarray) -> np.ndarray:
    """1 / d, with 0 where d is 0 (a row the smoother leaves alone)."""
    with np.errstate(divide="ignore"):
        return np.where(d != 0.0, 1.0 / d, 0.0)


def _unsigned(a: np.ndarray) -> np.ndarray:
    """A non-negative integer index array as uint32 (a view of an int32 array, no copy)."""
    a = np.ascontiguousarray(a)
    if a.dtype == np.uint32:
        return a
    if a.dtype == np.int32:
        return a.view(np.uint32)
    return a.astype(np.uint32)


@jit
def _smooth_down(ptr, ind, val, dinv, b, x, agg, bc, sweeps):
    """``sweeps`` (0 or 1) forward Gauss-Seidel sweeps from x = 0 on one level, then its
    residual summed into the next level's right-hand side ``bc``."""
    n = b.shape[0]
    for c in range(bc.shape[0]):
        bc[c] = 0.0
    if sweeps == 0:
        for i in range(n):
            x[i] = 0.0
            bc[agg[i]] += b[i]
        return
    for i in range(n):
        s = b[i]
        for k in range(ptr[i], ptr[i + 1]):
            j = ind[k]
            if j < i:
                s -= val[k] * x[j]
        x[i] = s * dinv[i]
    for i in range(n):
        s = b[i]
        for k in range(ptr[i], ptr[i + 1]):
            s -= val[k] * x[ind[k]]
        bc[agg[i]] += s


@jit
def _smooth_up(ptr, ind, val, dinv, b, x, agg, xc, omega, sweeps):
    """The coarse correction (scaled by ``omega``) added on one level, then ``sweeps``
    backward Gauss-Seidel sweeps."""
    n = b.shape[0]
    for i in range(n):
        x[i] += omega * xc[agg[i]]
    for _ in range(sweeps):
        for i in range(n - 1, -1, -1):
            s = b[i]
            for k in range(ptr[i], ptr[i + 1]):
                s -= val[k] * x[ind[k]]
            x[i] += s * dinv[i]


@jit
def _level(lev, row_off, ptr_off, nnz_off, fptr, find, fval, indptr, indices, data):
    """The CSR arrays of level ``lev``."""
    if lev == 0:
        return fptr, find, fval
    n = row_off[lev + 1] - row_off[lev]
    p0 = ptr_off[lev]
    return (indptr[p0:p0 + n + 1], indices[nnz_off[lev]:nnz_off[lev + 1]],
            data[nnz_off[lev]:nnz_off[lev + 1]])


@jit
def _residual(ptr, ind, val, b, x, out):
    """out = b - A x on one level."""
    for i in range(b.shape[0]):
        s = b[i]
        for k in range(ptr[i], ptr[i + 1]):
            s -= val[k] * x[ind[k]]
        out[i] = s


@jit
def _vcycle(fptr, find, fval, row_off, ptr_off, nnz_off, indptr, indices, data, dinv, agg,
            cinv, omega, r, z, bb, xx, keep, pre, post, gamma):
    """z = M^-1 r by one cycle: V (gamma 1) or W (gamma 2: the coarse problem of every level
    above the two coarsest is solved by two cycles, the second on the residual of the
    first); bb, xx, keep: scratch of the total size of all levels.

    Written as a loop over levels, not recursively: numba's on-disk cache of recursive
    functions crashes on reload (numba issue 6061)."""
    nlev = row_off.shape[0] - 1
    n0 = row_off[1]
    for i in range(n0):
        bb[i] = r[i]
    visits = np.zeros(nlev, dtype=np.int64)
    lev = 0
    down = True
    while True:
        r0 = row_off[lev]
        r1 = row_off[lev + 1]
        if down and lev == nlev - 1:
            nl = r1 - r0
            for i in range(nl):
                s = 0.0
                for j in range(nl):
                    s += cinv[i, j] * bb[r0 + j]
                xx[r0 + i] = s
            if lev == 0:
                break
            lev -= 1
            down = False
            continue
        r2 = row_off[lev + 2]
        ptr, ind, val = _level(lev, row_off, ptr_off, nnz_off, fptr, find, fval, indptr,
                               indices, data)
        if down:  # restrict to the coarse level and solve there
            _smooth_down(ptr, ind, val, dinv[r0:r1], bb[r0:r1], xx[r0:r1], agg[r0:r1],
                         bb[r1:r2], pre)
            visits[lev] = 0
            lev += 1
            continue
        # back from the coarse level
        visits[lev] += 1
        if gamma == 2 and lev + 2 < nlev:
            if visits[lev] == 1:  # again, on the residual of the first coarse solution
                cptr, cind, cval = _level(lev + 1, row_off, ptr_off, nnz_off, fptr, find,
                                          fval, indptr, indices, data)
                for i in range(r1, r2):
                    keep[i] = xx[i]
                _residual(cptr, cind, cval, bb[r1:r2], keep[r1:r2], bb[r1:r2])
                lev += 1
                down = True
                continue
            for i in range(r1, r2):
                xx[i] += keep[i]
        _smooth_up(ptr, ind, val, dinv[r0:r1], bb[r0:r1], xx[r0:r1], agg[r0:r1], xx[r1:r2],
                   omega, post)
        if lev == 0:
            break
        lev -= 1
    for i in range(n0):
        z[i] = xx[i]


def vcycle(hier: Hierarchy, r: np.ndarray, omega: float = OVERCORRECTION,
           pre: int = PRE_SWEEPS, post: int = POST_SWEEPS, gamma: int = GAMMA) -> np.ndarray:
    """One V-cycle of ``hier`` applied to ``r`` (the preconditioner as a function, for
    scipy's solvers)."""
    total = int(hier.row_off[-1])
    z = np.empty(len(r))
    _vcycle(hier.fine_indptr, hier.fine_indices, hier.fine_data, hier.row_off, hier.ptr_off,
            hier.nnz_off, hier.indptr, hier.indices, hier.data, hier.dinv, hier.agg,
            hier.coarse_inverse, omega,
            np.ascontiguousarray(r, dtype=np.float64).ravel(), z, np.empty(total),
            np.empty(total), np.empty(total), pre, post, gamma)
    return z


def solve_amg(hier: Hierarchy, b: np.ndarray, x: np.ndarray, tol: float, maxiter: int,
              omega: float = OVERCORRECTION, pre: int = PRE_SWEEPS,
              post: int = POST_SWEEPS, gamma: int = GAMMA) -> tuple[int, int]:
    """Solve A x = b in place on ``x`` (the initial guess on entry) by BiCGSTAB
    preconditioned with one V-cycle of ``hier`` (built from A by :func:`build_hierarchy`;
    its level 0 is A). Returns (iterations, status), as
    :func:`sphkit.sph.solvers.krylov.bicgstab`."""
    from sphkit.sph.solvers.krylov import MULTIGRID, bicgstab  # it imports this module

    return bicgstab(hier.fine_indptr, hier.fine_indices, hier.fine_data, b, x, tol, maxiter,
                    MULTIGRID, hier.dinv, hier.row_off, hier.ptr_off, hier.nnz_off,
                    hier.indptr, hier.indices, hier.data, hier.agg, hier.coarse_inverse,
                    omega, pre, post, gamma)

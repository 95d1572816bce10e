"""The pressure Poisson system of isph_three_step: assembly into CSR and its solvers.

Assembly goes straight from the neighbour pair list into CSR in two jitted passes (rows into
a padded buffer sized from the pair list, then a compaction), with int32 indices so that
scipy.sparse wraps the arrays without a copy; the buffers are kept and grown, never rebuilt
per step. Solvers: scipy's preconditioned Krylov methods, a sparse direct solve, and the
paper's explicit Jacobi iteration (eq. 39). BiCGSTAB with the aggregation-multigrid
preconditioner (the default; sphkit/sph/solvers/amg.py), the Jacobi one or none runs sphkit's
compiled iteration (sphkit/sph/solvers/krylov.py; scipy's is kept for comparison,
``backend="scipy"``), the other combinations run scipy's. Every solve
reports its iterations and the true relative residual ||b - A x|| / ||b||, computed after
the solve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sphkit.api.errors import ConfigError
from sphkit.sph.blas_threads import blas_threads
from sphkit.sph.solvers.amg import (
    POST_SWEEPS,
    Hierarchy,
    _remap,
    _unsigned,
    build_hierarchy,
    last_level_inverse,
    reuse_hierarchy,
    solve_amg,
    vcycle,
)
from sphkit.sph.solvers.krylov import bicgstab_jacobi, residual_norm
from sphkit_plugins.schemes._isph_loops import jacobi_solve, ppe_loops

#: a multigrid-preconditioned solve with one smoothing sweep that has not converged after
#: this many iterations is restarted with two, and the system keeps two from then on
ESCALATE_AFTER = 30


@dataclass
class SolveResult:
    """What one PPE solve did: iterations (Krylov iterations or Jacobi sweeps; 1 for a
    direct solve), the true relative residual, whether it met the tolerance, seconds spent
    building the preconditioner and solving."""

    iterations: int
    residual: float
    converged: bool
    setup_time: float
    solve_time: float


class PressureSystem:
    """Assembles and solves the PPE for one simulation (buffers persist across steps)."""

    def __init__(self, kernel, options, multiphase: bool = False) -> None:
        """``multiphase``: several densities (materials or bodies), assembled with the
        volume form of the Laplacian (see ``ppe_loops``)."""
        self.options = options
        self._fill, self._compact = ppe_loops(kernel, multiphase)
        self._pcols = np.zeros(0, dtype=np.int32)
        self._pvals = np.zeros(0)
        self._indices = np.zeros(0, dtype=np.int32)
        self._data = np.zeros(0)
        if options.preconditioner == "amg":
            try:
                import pyamg  # noqa: F401
            except ImportError:
                raise ConfigError(
                    "scheme.ppe.preconditioner = 'amg' needs the pyamg package, which is not "
                    "installed (pip install pyamg); allowed without it: jacobi, ilu, none"
                ) from None
        # the assembled CSR arrays; the scipy matrix over them is made when asked for
        # (its constructor's checks cost ~0.15 ms a step at 10k unknowns)
        self._csr: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._matrix: sp.csr_matrix | None = None
        self.rhs: np.ndarray | None = None
        self.diag: np.ndarray | None = None
        self._ids: np.ndarray | None = None  # particle ids of the unknowns' owners
        # multigrid hierarchy kept between solves: the one last built, its level-1
        # aggregate per particle id, solves since it was built, iterations of its first solve
        self._base = None
        self._agg_by_id = np.zeros(0, dtype=np.int64)
        self._age = 0
        self._base_its = 0
        self.last_iterations = 0  # of the last solve with the scheme's options
        #: hierarchies built and reused since the system was created
        self.builds = 0
        self.reuses = 0
        #: Gauss-Seidel sweeps after each coarse correction of the multigrid cycle; raised
        #: to 2 for good the first time a solve with 1 needs more than ESCALATE_AFTER
        #: iterations (see _amg.py: one sweep is the cheapest on the PPE, two are robust on
        #: strongly non-symmetric matrices)
        self.sweeps = POST_SWEEPS

    # -- continuation ------------------------------------------------------------------------
    #: the kept hierarchy's arrays that :func:`reuse_hierarchy` reads (its finest level is
    #: always the new matrix, so ``fine_*`` are not kept; the dense coarse inverse, up to
    #: 150 x 150 float64, is computed again from the last level)
    _KEPT = ("row_off", "ptr_off", "nnz_off", "indptr", "indices", "data", "dinv", "agg")

    def restart_state(self) -> dict:
        """What the next solves read of the multigrid reuse: the kept hierarchy (None if
        none), its aggregate table, age, first-solve iterations, the sweeps, the counters."""
        out: dict = {"agg_by_id": self._agg_by_id.copy(), "age": self._age,
                     "base_its": self._base_its, "last_iterations": self.last_iterations,
                     "builds": self.builds, "reuses": self.reuses, "sweeps": self.sweeps,
                     "has_base": self._base is not None}
        if self._base is not None:
            out.update({f"base.{k}": getattr(self._base, k).copy() for k in self._KEPT})
        return out

    def restore_state(self, state: dict) -> None:
        """Set what :meth:`restart_state` saved."""
        self._agg_by_id = np.asarray(state["agg_by_id"], dtype=np.int64)
        self._age, self._base_its = int(state["age"]), int(state["base_its"])
        self.last_iterations, self.sweeps = int(state["last_iterations"]), int(state["sweeps"])
        self.builds, self.reuses = int(state["builds"]), int(state["reuses"])
        self._base = None
        if state["has_base"]:
            empty = np.zeros(0, dtype=np.uint32)
            base = Hierarchy(empty, empty, np.zeros(0), coarse_inverse=np.zeros((0, 0)),
                             **{k: state[f"base.{k}"] for k in self._KEPT})
            if base.levels >= 2:  # a one-level hierarchy is never reused
                with blas_threads(1):  # as the build computed it (inside solve)
                    base.coarse_inverse = last_level_inverse(base)
            self._base = base

    # -- assembly ----------------------------------------------------------------------------
    def assemble(self, rowpart, rowtype, col, pfix, src, pos, rho, m, kind, start, index, h,
                 px, py, eta2, gx, gy, ids=None, row_scale=None) -> None:
        """Build the matrix and right-hand side for the unknowns owned by ``rowpart``;
        ``ids``: the particle ids of those owners, which lets the multigrid hierarchy be
        reused by the next solves (``ppe.multigrid_rebuild_every``).

        ``row_scale`` (one positive factor per unknown, or None) multiplies each row and its
        right-hand side after assembly: the scheme passes rho_0 h^2 for the Laplace rows
        (units 1 / (kg m^-3 m^2) times Pa) and 1 for the extrapolation rows (units of Pa),
        so that every row is an equation in pascals whose coefficients depend on the
        particle arrangement only. Unscaled, the two kinds of row differ by the factor
        1 / (rho h^2), 10 at the lab-scale dam break and 1e-5 at 1000 times its size, where
        the relative residual then measured the extrapolation rows alone and the solves
        took 4 -> 90 iterations before diverging. The solution is the same; the
        tolerance ||b - A x|| / ||b|| is then a dimensionless, scale-free test."""
        self._ids = None if ids is None else np.asarray(ids, dtype=np.int64)
        n = len(rowpart)
        counts = (start[rowpart + 1] - start[rowpart] + 1).astype(np.int64)
        pstart = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=pstart[1:])
        size = int(pstart[-1])
        if len(self._pcols) < size:
            grow = int(size * 1.25) + 16
            self._pcols = np.zeros(grow, dtype=np.int32)
            self._pvals = np.zeros(grow)
        rowlen = np.empty(n, dtype=np.int64)
        rhs = np.empty(n)
        diag = np.empty(n)
        # unknowns are numbered 0..n-1 by their owners; more particles mapped to unknowns
        # than unknowns means some share one (dummy walls copying their edge particle)
        aliased = bool(np.count_nonzero(col >= 0) > n)
        self._fill(rowpart, rowtype, col, pfix, src, pos, rho, m, kind, start, index, h, px,
                   py, eta2, gx, gy, pstart, self._pcols, self._pvals, rowlen, rhs, diag,
                   aliased)
        indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(rowlen, out=indptr[1:])
        nnz = int(indptr[-1])
        if len(self._indices) < nnz:
            grow = int(nnz * 1.25) + 16
            self._indices = np.zeros(grow, dtype=np.int32)
            self._data = np.zeros(grow)
        indices = self._indices[:nnz]
        data = self._data[:nnz]
        self._compact(pstart, self._pcols, self._pvals, indptr, indices, data)
        if row_scale is not None:
            row_scale = np.asarray(row_scale, dtype=float)
            data *= np.repeat(row_scale, rowlen)
            rhs *= row_scale
            diag *= row_scale
        self._csr, self._matrix = (indptr, indices, data), None
        self.rhs, self.diag = rhs, diag

    @property
    def matrix(self) -> sp.csr_matrix | None:
        """The assembled matrix as a scipy CSR matrix (over the system's arrays, no copy)."""
        if self._matrix is None and self._csr is not None:
            indptr, indices, data = self._csr
            n = len(indptr) - 1
            self._matrix = sp.csr_matrix((data, indices, indptr), shape=(n, n), copy=False)
        return self._matrix

    @matrix.setter
    def matrix(self, A: sp.csr_matrix) -> None:
        A = sp.csr_matrix(A)
        self._matrix, self._csr = A, (A.indptr, A.indices, A.data)

    # -- solvers -----------------------------------------------------------------------------
    def _preconditioner(self, A: sp.csr_matrix, diag: np.ndarray, o):
        kind = o.preconditioner
        if kind == "none":
            return None
        if kind == "jacobi":
            return sp.dia_matrix((1.0 / diag, [0]), shape=A.shape)
        if kind == "aggregation":
            hier = build_hierarchy(A.indptr, A.indices, A.data, diag)
            return spla.LinearOperator(A.shape, lambda r: vcycle(hier, r))
        if kind == "ilu":
            ilu = spla.spilu(A.tocsc(), drop_tol=o.ilu_drop_tolerance,
                             fill_factor=o.ilu_fill_factor)
            return spla.LinearOperator(A.shape, ilu.solve)
        import pyamg

        ml = pyamg.smoothed_aggregation_solver(A, symmetry="nonsymmetric", max_coarse=200)
        return ml.aspreconditioner(cycle="V")

    def solve(self, x: np.ndarray, options=None, backend: str = "numba") -> SolveResult:
        """Solve the assembled system in place on ``x`` (the warm start on entry), with the
        scheme's PPE options or, for comparisons, other ``options``; ``backend = "scipy"``
        runs scipy's BiCGSTAB where sphkit's compiled one would run."""
        if backend not in ("numba", "scipy"):
            raise ValueError(f"PressureSystem.solve: backend {backend!r}; allowed: numba, "
                             "scipy")
        with blas_threads(1):  # BLAS and numba threads contend: sphkit.sph.blas_threads
            return self._solve(x, options or self.options, backend, reuse=options is None)

    def _hierarchy(self, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                   diag: np.ndarray, o, reuse: bool):
        """The multigrid hierarchy of the CSR matrix A: the kept one's coarse levels under A
        while it is younger than ``o.multigrid_rebuild_every`` solves and its last solve took
        at most 2 iterations more than its first; else built anew. Returns (hierarchy,
        built)."""
        ids, base = self._ids, self._base
        if (reuse and ids is not None and base is not None and base.levels >= 2
                and self._age < o.multigrid_rebuild_every and len(ids) > 0
                and (self.last_iterations <= self._base_its + 2)):
            agg0, _ = _remap(self._agg_by_id, ids, _unsigned(indptr), _unsigned(indices), data)
            self._age += 1
            self.reuses += 1
            return reuse_hierarchy(base, indptr, indices, data, diag, agg0), False
        hier = build_hierarchy(indptr, indices, data, diag)
        self.builds += 1
        if reuse and ids is not None and o.multigrid_rebuild_every > 1:
            self._base, self._age = hier, 1
            table = np.full(int(ids.max()) + 1 if len(ids) else 0, -1, dtype=np.int64)
            if hier.levels >= 2:
                table[ids] = hier.agg[: len(ids)]
            self._agg_by_id = table
        return hier, True

    def _solve(self, x: np.ndarray, o, backend: str = "numba",
               reuse: bool = False) -> SolveResult:
        (indptr, indices, data), b, diag = self._csr, self.rhs, self.diag
        bnorm = float(np.linalg.norm(b))
        if bnorm == 0.0:
            x[:] = 0.0
            return SolveResult(0, 0.0, True, 0.0, 0.0)
        if not o.warm_start:
            x[:] = 0.0
        t0 = time.perf_counter()
        setup = 0.0
        if o.solver == "jacobi":
            it, _ = jacobi_solve(indptr, indices, data, diag, b, x, o.tolerance,
                                 o.max_iterations)
        elif (o.solver == "bicgstab" and o.preconditioner == "aggregation"
              and backend == "numba"):
            hier, built = self._hierarchy(indptr, indices, data, diag, o, reuse)
            setup = time.perf_counter() - t0
            guess = x.copy() if self.sweeps < 2 else None
            cap = o.max_iterations if guess is None else min(o.max_iterations, ESCALATE_AFTER)
            it, status = solve_amg(hier, b, x, o.tolerance, cap, post=self.sweeps)
            if status != 0 and guess is not None:
                self.sweeps = 2
                x[:] = guess
                more, _ = solve_amg(hier, b, x, o.tolerance, max(o.max_iterations - it, 1),
                                    post=self.sweeps)
                it += more
            if reuse:
                self.last_iterations = int(it)
                if built:
                    self._base_its = int(it)
        elif (o.solver == "bicgstab" and o.preconditioner in ("jacobi", "none")
              and backend == "numba"):
            d = diag if o.preconditioner == "jacobi" else np.ones_like(diag)
            # unsigned views of scipy's index arrays (no copy for int32): see _krylov.py
            it, _ = bicgstab_jacobi(_unsigned(indptr), _unsigned(indices), data, d, b, x,
                                    o.tolerance, o.max_iterations)
        elif o.solver == "direct":
            x[:] = spla.spsolve(self.matrix.tocsc(), b, permc_spec="COLAMD")
            it = 1
        else:
            A = self.matrix
            M = self._preconditioner(A, diag, o)
            setup = time.perf_counter() - t0
            count = [0]

            def cb(_):
                count[0] += 1

            kw = dict(rtol=o.tolerance, atol=0.0, maxiter=o.max_iterations, M=M, callback=cb)
            if o.solver == "cg":
                sol, _ = spla.cg(A, b, x0=x, **kw)
            elif o.solver == "bicgstab":
                sol, _ = spla.bicgstab(A, b, x0=x, **kw)
            else:
                sol, _ = spla.gmres(A, b, x0=x, restart=o.gmres_restart,
                                    callback_type="pr_norm", **kw)
            x[:] = sol
            it = count[0]
        t1 = time.perf_counter()
        res = residual_norm(_unsigned(indptr), _unsigned(indices), data, b, x) / bnorm
        ok = bool(np.isfinite(res) and res <= o.tolerance * (1.0 + 1e-6))
        if o.solver == "direct":
            ok = bool(np.isfinite(res))
        return SolveResult(int(it), res, ok, setup, t1 - t0 - setup)

"""Multigrid cycle variants of the PPE preconditioner on pressure systems of the 12k dam
break, and on two model problems.

Usage:  python benchmarks/bench_amg_cycles.py [--systems 6] [--repeat 9]

The dam break is bench_isph.py's (PySPH's geometry, 12,250 particles); from t = 0.3 s one
PPE is captured every 20 steps (matrix, right-hand side and the scheme's warm start). Each
variant solves every captured system with a fresh hierarchy to the scheme's tolerance
(1e-4) with the compiled BiCGSTAB; the solve (hierarchy excluded) is timed, best of
--repeat. Variants: V- or W-cycle, backward Gauss-Seidel sweeps after the coarse correction,
over-correction factor. Then the iterations of each on the 5-point Poisson problem (256^2,
tolerance 1e-8) and on upwinded convection-diffusion at cell Peclet 10 (60^2, 1e-10; 300
is the cap, i.e. a stall). Prints mean iterations, mean solve time and the ratio to the
default, W(0,1) x1.6.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = [("W", 1, 1.6), ("W", 2, 1.6), ("W", 1, 1.3), ("W", 1, 2.0), ("V", 2, 1.6),
            ("V", 1, 1.6)]


def capture(count: int) -> list[tuple]:
    """``count`` PPEs of the dam break, one every 20 steps from t = 0.3 s."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_isph

    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config

    dx = bench_isph.dx_for(bench_isph.PYSPH["particles"], "pysph")
    cfg = load_config(bench_isph.EXAMPLES["isph"], overrides={
        **bench_isph.GEOMETRY["pysph"], "scene.dx": dx, "run.progress": False})
    sim = assemble(cfg)
    sc = sim.scheme
    sc.initialise()
    systems = []
    step = 0
    while len(systems) < count:
        dt = sc.time_step()
        sc.step(dt)
        sim.t += dt
        step += 1
        if sim.t >= 0.3 and step % 20 == 0:
            A = sc.ppe.matrix
            systems.append((A.copy(), sc.ppe.rhs.copy(), sc.ppe.diag.copy(),
                            sc.ppe_guess.copy()))
    return systems


def model_problems():
    import scipy.sparse as sp

    def lap1d(n, lower=-1.0, mid=2.0):
        return sp.diags([lower, mid, -1.0], [-1, 0, 1], shape=(n, n))

    n = 256
    eye = sp.identity(n)
    poisson = sp.csr_matrix(sp.kron(eye, lap1d(n)) + sp.kron(lap1d(n), eye))
    n, pe = 60, 10.0
    eye = sp.identity(n)
    convdiff = sp.csr_matrix(sp.kron(eye, lap1d(n, -1.0 - pe, 2.0 + pe))
                             + sp.kron(lap1d(n), eye))
    return [("Poisson 256^2", poisson, 1e-8), ("convection-diffusion Pe 10", convdiff, 1e-10)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--systems", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args()
    import numpy as np

    from sphkit.sph.solvers import amg as _amg

    systems = capture(args.systems)
    print(f"{len(systems)} dam-break PPEs, {systems[0][0].shape[0]} unknowns and "
          f"{systems[0][0].nnz} non-zeros in the first; tolerance 1e-4, best of "
          f"{args.repeat}")
    hiers = [_amg.build_hierarchy(A.indptr, A.indices, A.data, d) for A, _, d, _ in systems]
    results = {}
    for cycle, post, omega in VARIANTS:
        its, ms = [], []
        for (A, b, _, x0), hier in zip(systems, hiers, strict=True):
            best = math.inf
            for _ in range(args.repeat):
                x = x0.copy()
                t0 = time.perf_counter()
                it, status = _amg.solve_amg(hier, b, x, 1e-4, 1000, omega=omega, post=post,
                                            gamma=1 if cycle == "V" else 2)
                best = min(best, time.perf_counter() - t0)
            res = np.linalg.norm(b - A @ x) / np.linalg.norm(b)
            if status != 0 or res > 1e-4 * (1 + 1e-6):
                raise SystemExit(f"{cycle}(0,{post}) x{omega:g}: did not converge ({res:.1e})")
            its.append(it)
            ms.append(1e3 * best)
        model = []
        for _, M, tol in model_problems():
            b = np.random.default_rng(0).standard_normal(M.shape[0])
            h = _amg.build_hierarchy(M.indptr, M.indices, M.data, M.diagonal())
            it, _ = _amg.solve_amg(h, b, np.zeros_like(b), tol, 300, omega=omega, post=post,
                                   gamma=1 if cycle == "V" else 2)
            model.append(it)
        results[f"{cycle}(0,{post}) x{omega:g}"] = (np.mean(its), np.mean(ms), model)
    base = results["W(0,1) x1.6"][1]
    names = [name for name, _, _ in model_problems()]
    print(f"{'cycle':14s} {'iterations':>10s} {'solve ms':>9s} {'/ default':>9s} | "
          + " | ".join(f"{n} its" for n in names))
    for label, (it, ms, model) in results.items():
        print(f"{label:14s} {it:10.2f} {ms:9.2f} {ms / base:9.2f} | "
              + " | ".join(f"{m:>{len(n) + 4}d}" for m, n in zip(model, names, strict=True)))


if __name__ == "__main__":
    main()

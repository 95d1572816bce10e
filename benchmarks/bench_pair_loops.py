"""Pair-loop and neighbour-search costs on the 12k-particle dam break, and what two of their
design choices buy: branch-free kernels and the branch-free candidate test of the search.

Usage:  python benchmarks/bench_pair_loops.py [--threads 2] [--repeat 30]

The particles are those of bench_isph.py's case (PySPH's dam-break geometry, 12,250
particles) after 0.3 s of ISPH. Timed, best of --repeat calls:

* isph_three_step's number-density loop (summation density and div r) with the built-in
  cubic spline, and with the same kernel written with branches on q (``if q < 1 ... elif
  q < 2``, the textbook form, defined here); and the loop in its earlier form, which skipped
  pairs beyond the support with a test (``if r2 >= rc2: continue``), with either kernel;
* the pair pass of the neighbour search writing every candidate to a scratch slot (the
  one-pass path of later builds) and branching on the distance test (the exact second pass
  used as a fallback), and with cells of rc, rc / 2 and rc / 3 (``neighbors.REACH``).

Prints pairs per second and the ratios.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))
    import numba
    import numpy as np

    from sphkit.api.plugins import Kernel
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.sph.jit import jit
    from sphkit_plugins.kernels.cubic_spline import CubicSpline
    from sphkit_plugins.schemes._isph_loops import number_density_loop

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_isph

    numba.set_num_threads(args.threads)
    dx = bench_isph.dx_for(bench_isph.PYSPH["particles"], "pysph")
    cfg = load_config(bench_isph.EXAMPLES["isph"], overrides={
        **bench_isph.GEOMETRY["pysph"], "scene.dx": dx, "run.progress": False})
    sim = assemble(cfg)
    sc = sim.scheme
    sc.initialise()
    while sim.t < 0.3:
        dt = sc.time_step()
        sc.step(dt)
        sim.t += dt
    ps, nb = sim.particles, sim.neighbors
    pairs = nb.pair_count

    @jit
    def f_branchy(q):
        if q < 1.0:
            return (2.0 - q) ** 3 - 4.0 * (1.0 - q) ** 3
        if q < 2.0:
            return (2.0 - q) ** 3
        return 0.0

    @jit
    def df_branchy(q):
        if q < 1.0:
            return -3.0 * (2.0 - q) ** 2 + 12.0 * (1.0 - q) ** 2
        if q < 2.0:
            return -3.0 * (2.0 - q) ** 2
        return 0.0

    class BranchyCubic(Kernel):
        name = "cubic_spline_branchy"
        support = 2.0
        sigma2d = CubicSpline.sigma2d
        f = f_branchy
        df = df_branchy

    def best(fn) -> float:
        fn()
        out = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fn()
            out = min(out, time.perf_counter() - t0)
        return out

    n = len(ps)
    results = {}
    outs = {}
    variants = (("branch-free", number_density_loop(CubicSpline)),
                ("branchy", number_density_loop(BranchyCubic)),
                ("tested, branch-free", tested_number_density(CubicSpline)),
                ("tested, branchy", tested_number_density(BranchyCubic)))
    for label, loop in variants:
        sigma, divr, nf = np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)

        def call(loop=loop, sigma=sigma, divr=divr, nf=nf):
            loop(ps.pos, ps.rho, ps.m, ps.kind, nb.start, nb.index, sim.h, nb.px, nb.py,
                 sigma, divr, nf)

        results[label] = best(call)
        outs[label] = (sigma, divr, nf)
    diff = float(np.max(np.abs(outs["branch-free"][0] - outs["branchy"][0]))
                 / np.max(outs["branchy"][0]))
    print(f"{n} particles, {pairs} pairs ({pairs / n:.1f} a particle), "
          f"{numba.get_num_threads()} thread(s), best of {args.repeat}")
    print("number-density loop (isph_three_step), cubic spline; 'tested': the loop's earlier "
          "form with the r < support test:")
    base = results["branch-free"]
    for label, t in results.items():
        print(f"  {label:20s} {1e3 * t:6.2f} ms  {pairs / t / 1e6:7.1f} M pairs/s  "
              f"time / branch-free {t / base:.2f}")
    print(f"  largest relative difference of the summation density, branchy against "
          f"branch-free: {diff:.1e}")

    # the neighbour search's pair pass, on the list's own cell arrays
    from sphkit.sph import neighbors as nbm

    rc = nb.cutoff + nb.skin
    pos = ps.pos
    lo = pos.min(axis=0)

    def cells(reach):
        width = rc / reach
        ncell = (np.floor((pos.max(axis=0) - lo) / width).astype(np.int64) + 1)
        cx, cy, order, cell_start = nbm._cell_sort(pos, lo[0], lo[1], width, width,
                                                   int(ncell[0]), int(ncell[1]))
        return (pos, order, cell_start, cx, cy, ncell[0], ncell[1], 0.0, 0.0, rc * rc)

    counts = np.zeros(n, dtype=np.int64)
    common = cells(nbm.REACH)
    nbm._pairs(*common, np.zeros(n + 1, dtype=np.int64), 0, False, np.zeros(1, np.int64),
               counts, nbm.REACH)
    start = np.concatenate([[0], np.cumsum(counts)])
    stride = int(counts.max()) + 2
    buf = np.empty(n * stride, dtype=np.int64)
    index = np.empty(start[-1], dtype=np.int64)
    offsets = np.arange(n, dtype=np.int64) * stride
    t_scratch = best(lambda: nbm._pairs(*common, offsets, stride - 1, True, buf, counts,
                                        nbm.REACH))
    t_branch = best(lambda: nbm._pairs(*common, start, n, False, index, counts, nbm.REACH))
    t_reach = {}
    for reach in (1, 2, 3):
        c = cells(reach)
        t_reach[reach] = best(lambda c=c, reach=reach: nbm._pairs(
            *c, offsets, stride - 1, True, buf, counts, reach))
    print("neighbour search, pair pass (listing every pair):")
    print(f"  scratch slot {1e3 * t_scratch:6.2f} ms   branch on the test {1e3 * t_branch:6.2f} ms"
          f"   ratio {t_branch / t_scratch:.2f}")
    print(f"  cells of rc / reach (REACH = {nbm.REACH} is the default), scratch slot: "
          + ", ".join(f"reach {r} {1e3 * t:.2f} ms" for r, t in t_reach.items()))


def tested_number_density(kernel):
    """The number-density loop as it was before the r < support test was dropped (a
    reference for the timing only)."""
    from sphkit.sph.jit import jit, prange
    from sphkit.sph.kernel_ops import kernel_ops
    from sphkit.sph.neighbors import min_image

    ops = kernel_ops(kernel)
    w, dwdr, support = ops.w, ops.dwdr, ops.support

    @jit(parallel=True)
    def number_density(pos, rho, m, kind, start, index, h, px, py, sigma, divr, nfluid):
        rc2 = (support * h) ** 2
        w0 = w(0.0, h)
        for i in prange(pos.shape[0]):
            s = w0
            d = 0.0
            c = 0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx = min_image(pos[i, 0] - pos[j, 0], px)
                dy = min_image(pos[i, 1] - pos[j, 1], py)
                r2 = dx * dx + dy * dy
                if r2 >= rc2:
                    continue
                r = math.sqrt(r2)
                s += w(r, h)
                if kind[j] == 0:
                    c += 1
                if r > 0.0:
                    d -= m[j] / rho[j] * dwdr(r, h) * r
            sigma[i] = s
            divr[i] = d
            nfluid[i] = c

    return number_density


if __name__ == "__main__":
    main()

"""ISPH and WCSPH on the same dam break: per-step cost, dt, simulated seconds per wall second,
the time split (neighbour search, PPE assembly, PPE solve, the rest), and the PPE solvers.

Usage:  python benchmarks/bench_isph.py [--size 12234] [--threads 2] [--sim-time 0.2]
                                        [--geometry pysph|ko] [--solvers]

The dam break is bench_wcsph.py's: by default PySPH's stock 2D case (column 1 m x 2 m in a
4 m x 4 m tank), at the spacing that gives --size particles (fluid + 3 wall rows); the
comparison with PySPH 1.0b2's incompressible schemes on the same case is
benchmarks/bench_anchors.py isph, which runs them side by side. WCSPH runs
examples/dam_break.toml, ISPH examples/dam_break_isph.toml (each scheme's own kernel and
settings), with the geometry and spacing overridden. Each scheme runs in a fresh
process and, by default, goes to T = t sqrt(2 g / L) = 3 (the front's validation span,
whose statistics against Koshizuka & Oka are printed, so speed is read at known accuracy);
the first step (numba compilation or cache load) is timed apart. With --solvers the PPE of
one ISPH step is solved by every solver and preconditioner and timed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"wcsph": ROOT / "examples" / "dam_break.toml",
            "isph": ROOT / "examples" / "dam_break_isph.toml"}
GEOMETRY = {
    "pysph": {"scene.column_width": 1.0, "scene.column_height": 2.0,
              "scene.tank_length": 4.0, "scene.tank_height": 4.0},
    "ko": {},
}
#: the particle count of PySPH 1.0b2's stock dam break at dx = 0.015; ratios against PySPH
#: come only from benchmarks/bench_anchors.py isph, which runs it beside sphkit
PYSPH = {"particles": 12234}
WARM_STEPS = 5


def dx_for(n_target: int, geometry: str) -> float:
    """Particle spacing giving about n_target particles (fluid + 3 wall layers)."""
    from sphkit.engine.assembly import plan
    from sphkit.engine.config import load_config

    lo, hi = 1e-4, 0.2
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        cfg = load_config(EXAMPLES["isph"], overrides={**GEOMETRY[geometry], "scene.dx": mid})
        n = sum(plan(cfg).counts.values())
        lo, hi = (lo, mid) if n < n_target else (mid, hi)
    return math.sqrt(lo * hi)


class _Timed:
    """Wraps a NeighborList method to add its wall time to a counter."""

    def __init__(self, fn, box):
        self.fn, self.box = fn, box

    def __call__(self, *a, **k):
        t0 = time.perf_counter()
        try:
            return self.fn(*a, **k)
        finally:
            self.box[0] += time.perf_counter() - t0


def front_metrics(times, fronts, column_width, g=9.81) -> dict:
    """r and NSE of the surge front against Koshizuka & Oka (T <= 3), as
    sphkit.reference.validation.front_statistics computes them from a run's probes."""
    import numpy as np

    from sphkit.reference import data, metrics
    from sphkit.reference.validation import KO

    ref = data.load(KO)
    t_ref, z_ref = ref[ref.dtype.names[0]], ref[ref.dtype.names[1]]
    keep = t_ref <= 3.0 + 1e-12
    z = np.asarray(fronts)
    T = np.asarray(times) * np.sqrt(2 * g / z[0])
    stats = metrics.all_metrics(z_ref[keep], np.interp(t_ref[keep], T, z / z[0]))
    return {k: stats[k] for k in ("r", "NSE", "RMSE")}


def worker(scheme: str, dx: float, geometry: str, sim_time: float,
           extra: dict | None = None) -> dict:
    """Runs in the child process: the first step (compile or cache load) timed apart, then
    the dam break stepped from there to ``sim_time`` (0: to T = t sqrt(2 g / L) = 3);
    ``extra``: config overrides (dotted keys)."""
    import numba
    import numpy as np

    from sphkit.api.particles import FLUID
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config

    cfg = load_config(EXAMPLES[scheme], overrides={**GEOMETRY[geometry], "scene.dx": dx,
                                                   "run.progress": False, **(extra or {})})
    width = cfg.scene.options.column_width
    end = sim_time or 3.0 / math.sqrt(2 * 9.81 / width) * 1.02
    t0 = time.perf_counter()
    sim = assemble(cfg)
    sc = sim.scheme
    sc.initialise()
    ps = sim.particles

    def front():
        return float(ps.pos[ps.indices(FLUID), 0].max() + 0.5 * sim.dx)

    times, fronts = [0.0], [front()]
    dt = sc.time_step()
    sc.step(dt)
    t_sim = dt
    times.append(t_sim)
    fronts.append(front())
    compile_s = time.perf_counter() - t0
    nbox = [0.0]
    sim.neighbors.update = _Timed(sim.neighbors.update, nbox)
    timers = getattr(sc, "timers", None)
    if timers is not None:
        for k in timers:
            timers[k] = 0.0
    steps, iters = 0, []
    t1 = time.perf_counter()
    while t_sim < end:
        dt = sc.time_step()
        sc.step(dt)
        t_sim += dt
        steps += 1
        times.append(t_sim)
        fronts.append(front())
        if timers is not None:
            iters.append(sc.last.iterations)
    wall = time.perf_counter() - t1
    split = {"neighbours": nbox[0]}
    if timers is not None:
        split["assembly"] = timers["assembly"]
        split["solve"] = timers["solve"]
    split["rest"] = wall - sum(split.values())
    out = {"scheme": scheme, "particles": len(sim.particles),
           "threads": numba.get_num_threads(), "steps": steps + 1, "sim_time": t_sim,
           "mean_dt": t_sim / (steps + 1), "wall_s": wall, "compile_s": compile_s,
           "ms_per_step": 1e3 * wall / steps, "sim_s_per_wall_s": (t_sim - times[1]) / wall,
           "split_ms": {k: 1e3 * v / steps for k, v in split.items()},
           "neighbor_builds": sim.neighbors.builds}
    if not sim_time:
        out["front_vs_KO"] = front_metrics(np.array(times), np.array(fronts), width)
    if iters:
        out["ppe_iterations_mean"] = sum(iters) / len(iters)
    return out


def solver_worker(dx: float, geometry: str) -> list[dict]:
    """One ISPH step's PPE solved by each solver: iterations, residual, time, difference
    from the sparse LU solution."""
    import numpy as np

    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    cfg = load_config(EXAMPLES["isph"], overrides={**GEOMETRY[geometry], "scene.dx": dx,
                                                   "run.progress": False})
    sim = assemble(cfg)
    sc = sim.scheme
    sc.initialise()
    for _ in range(WARM_STEPS + 11):
        sc.step(sc.time_step())
    ppe, x0 = sc.ppe, sc.ppe_guess
    # bicgstab with aggregation / jacobi / none runs sphkit's compiled iteration; "scipy"
    # rows run scipy's (with the same preconditioner)
    cases = [("direct", "none", 1e-4, "numba"), ("bicgstab", "aggregation", 1e-4, "numba"),
             ("bicgstab", "aggregation", 1e-4, "scipy"),
             ("bicgstab", "aggregation", 1e-3, "numba"),
             ("bicgstab", "aggregation", 1e-6, "numba"), ("gmres", "aggregation", 1e-4, "numba"),
             ("bicgstab", "jacobi", 1e-4, "numba"),
             ("bicgstab", "jacobi", 1e-4, "scipy"), ("bicgstab", "jacobi", 1e-3, "numba"),
             ("bicgstab", "jacobi", 1e-6, "numba"), ("gmres", "jacobi", 1e-4, "numba"),
             ("bicgstab", "ilu", 1e-4, "numba"), ("bicgstab", "none", 1e-4, "numba"),
             ("jacobi", "none", 1e-4, "numba")]
    try:
        import pyamg  # noqa: F401

        cases.append(("bicgstab", "amg", 1e-4, "numba"))
    except ImportError:
        pass
    rows = []
    ref = None
    for solver, pre, tol, backend in cases:
        best = None
        for _ in range(3 if solver != "jacobi" else 1):
            x = x0.copy()
            t0 = time.perf_counter()
            res = ppe.solve(x, PPEOptions(solver=solver, preconditioner=pre, tolerance=tol,
                                          max_iterations=200000), backend=backend)
            wall = time.perf_counter() - t0
            if best is None or wall < best:
                best, setup = wall, res.setup_time
        if ref is None:
            ref = x.copy()
        if backend == "scipy":
            solver = f"{solver} (scipy)"
        rows.append({"solver": solver, "preconditioner": pre, "tolerance": tol,
                     "iterations": res.iterations, "residual": res.residual,
                     "ms": 1e3 * best, "setup_ms": 1e3 * setup,
                     "error_vs_direct": float(np.linalg.norm(x - ref) / np.linalg.norm(ref))})
    rows += cycle_variants(ppe, x0, ref)
    return [{"unknowns": ppe.matrix.shape[0], "nnz": int(ppe.matrix.nnz)}, *rows]


def cycle_variants(ppe, x0, ref) -> list[dict]:
    """The multigrid cycle's choices on the same system (tolerance 1e-4): V- or W-cycle,
    Gauss-Seidel sweeps before/after the coarse correction and the over-correction factor;
    the default is W(0,1) with 1.6."""
    import numpy as np

    from sphkit.sph.solvers import amg as _amg

    A, b = ppe.matrix, ppe.rhs
    rows = []
    for cycle, pre, post, omega in [("W", 0, 1, 1.6), ("W", 0, 2, 1.6), ("W", 1, 1, 1.6),
                                    ("W", 0, 1, 1.3), ("W", 0, 1, 2.0), ("V", 0, 2, 1.6),
                                    ("V", 1, 1, 1.6), ("V", 0, 1, 1.6), ("V", 0, 2, 1.0)]:
        best = None
        for _ in range(3):
            x = x0.copy()
            t0 = time.perf_counter()
            hier = _amg.build_hierarchy(A.indptr, A.indices, A.data, ppe.diag)
            t1 = time.perf_counter()
            it, _ = _amg.solve_amg(hier, b, x, 1e-4, 1000, omega, pre, post,
                                   gamma=1 if cycle == "V" else 2)
            wall = time.perf_counter() - t0
            if best is None or wall < best:
                best, setup = wall, t1 - t0
        rows.append({"solver": f"{cycle}({pre},{post}) x{omega:g}",
                     "preconditioner": "aggregation",
                     "tolerance": 1e-4, "iterations": int(it),
                     "residual": float(np.linalg.norm(b - A @ x) / np.linalg.norm(b)),
                     "ms": 1e3 * best, "setup_ms": 1e3 * setup,
                     "error_vs_direct": float(np.linalg.norm(x - ref) / np.linalg.norm(ref))})
    return rows


def _parse_set(item: str) -> tuple[str, object]:
    """``KEY=VALUE`` with VALUE read as TOML (a bare word is a string)."""
    import tomllib

    key, sep, value = item.partition("=")
    if not sep or not key:
        raise SystemExit(f"--isph-set {item!r}: expected KEY=VALUE, e.g. scheme.alpha=0.5")
    try:
        return key.strip(), tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return key.strip(), value


def child(args: list[str], threads: int) -> object:
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    out = subprocess.run([sys.executable, __file__, *args], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=PYSPH["particles"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sim-time", type=float, default=0.0,
                    help="simulated s per run (default: to T = t sqrt(2 g / L) = 3)")
    ap.add_argument("--geometry", choices=sorted(GEOMETRY), default="pysph")
    ap.add_argument("--solvers", action="store_true", help="also compare the PPE solvers")
    ap.add_argument("--json", type=Path, help="write the results to this file")
    ap.add_argument("--isph-set", action="append", default=[], metavar="KEY=VALUE",
                    help="override an ISPH config key (TOML value), e.g. scheme.alpha=0.5; "
                         "repeatable")
    ap.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    ap.add_argument("--solver-worker", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        s, dx, geo, t, extra = args.worker
        print(json.dumps(worker(s, float(dx), geo, float(t), json.loads(extra))))
        return
    if args.solver_worker:
        print(json.dumps(solver_worker(float(args.solver_worker[0]), args.solver_worker[1])))
        return
    dx = dx_for(args.size, args.geometry)
    span = f"{args.sim_time} s simulated" if args.sim_time else "to T = 3"
    print(f"dam break ({args.geometry} geometry), dx = {dx:.5g} m, {args.threads} thread(s), "
          f"{span} (the first step, with compilation, timed apart)")
    results = {"dx": dx, "threads": args.threads, "geometry": args.geometry, "runs": []}
    print(f"{'scheme':>6} {'particles':>9} {'steps':>6} {'mean dt':>9} {'ms/step':>8} "
          f"{'sim s/wall s':>12} {'compile s':>9} | {'neigh':>6} {'assem':>6} {'solve':>6} "
          f"{'rest':>6} (ms/step)  PPE its")
    extra = dict(_parse_set(item) for item in args.isph_set)
    if extra:
        print(f"ISPH overrides: {extra}")
    for scheme in ("wcsph", "isph"):
        r = child(["--worker", scheme, repr(dx), args.geometry, repr(args.sim_time),
                   json.dumps(extra if scheme == "isph" else {})], args.threads)
        results["runs"].append(r)
        sp = r["split_ms"]
        print(f"{scheme:>6} {r['particles']:>9} {r['steps']:>6} {r['mean_dt']:>9.2e} "
              f"{r['ms_per_step']:>8.1f} {r['sim_s_per_wall_s']:>12.4f} {r['compile_s']:>9.2f} "
              f"| {sp['neighbours']:>6.1f} {sp.get('assembly', 0.0):>6.1f} "
              f"{sp.get('solve', 0.0):>6.1f} {sp['rest']:>6.1f}            "
              f"{r.get('ppe_iterations_mean', float('nan')):>5.1f}")
        if "front_vs_KO" in r:
            f = r["front_vs_KO"]
            print(f"{'':>6} wall time to T = 3: {r['wall_s'] + r['compile_s']:.1f} s; front vs "
                  f"Koshizuka & Oka (T <= 3): r {f['r']:.4f}, NSE {f['NSE']:.4f}, "
                  f"RMSE {f['RMSE']:.4f}")
    w, i = results["runs"]
    print(f"\nISPH / WCSPH: dt x{i['mean_dt'] / w['mean_dt']:.1f}, cost per step "
          f"x{i['ms_per_step'] / w['ms_per_step']:.1f}, simulated s per wall s "
          f"x{i['sim_s_per_wall_s'] / w['sim_s_per_wall_s']:.2f}")
    if args.geometry == "pysph":
        print("  against PySPH's SISPH and IISPH: python benchmarks/bench_anchors.py isph")
    if args.solvers:
        info, *rows = child(["--solver-worker", repr(dx), args.geometry], args.threads)
        results["solvers"] = [info, *rows]
        print(f"\nPPE of one step: {info['unknowns']} unknowns, {info['nnz']} non-zeros")
        print(f"{'solver':>16} {'precond':>11} {'tol':>7} {'its':>6} {'residual':>9} "
              f"{'ms':>8} {'setup ms':>8} {'|p - p_LU|/|p_LU|':>18}")
        for r in rows:
            print(f"{r['solver']:>16} {r['preconditioner']:>11} {r['tolerance']:>7.0e} "
                  f"{r['iterations']:>6} {r['residual']:>9.1e} {r['ms']:>8.1f} "
                  f"{r['setup_ms']:>8.1f} {r['error_vs_direct']:>18.1e}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()

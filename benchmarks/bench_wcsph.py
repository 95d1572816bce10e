"""WCSPH dam-break benchmark: particle-steps per second and simulated seconds per wall second.

Usage:  python benchmarks/bench_wcsph.py [--sizes 4000 12000 50000] [--threads 1 2]
                                         [--sim-time 0.05] [--geometry pysph|ko]

Each configuration runs in a fresh process (so the thread count and the peak memory are its
own). Compile time is reported separately: the first evaluation of every loop (numba
compiles or loads its cache) is timed apart from the steady stepping. The default geometry
is PySPH's stock 2D dam break (column 1 m x 2 m in a 4 m x 4 m tank, h = 1.3 dx, c0 = 10
sqrt(2 g H)), the case benchmarks/bench_anchors.py runs beside PySPH;
`--geometry ko` uses the Koshizuka & Oka column of examples/dam_break.toml.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dam_break.toml"
GEOMETRY = {
    "pysph": {"scene.column_width": 1.0, "scene.column_height": 2.0,
              "scene.tank_length": 4.0, "scene.tank_height": 4.0},
    "ko": {},
}
#: the particle count of PySPH 1.0b2's stock dam break at dx = 0.015 (4 wall rows); ratios
#: against PySPH come only from benchmarks/bench_anchors.py, which runs it beside sphkit
PYSPH_PARTICLES = 12234


def dx_for(n_target: int, geometry: str) -> float:
    """Particle spacing giving about n_target particles (fluid + 3 wall layers)."""
    from sphkit.engine.assembly import plan
    from sphkit.engine.config import load_config

    over = {**GEOMETRY[geometry]}
    lo, hi = 1e-4, 0.2
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        cfg = load_config(EXAMPLE, overrides={**over, "scene.dx": mid})
        n = sum(plan(cfg).counts.values())
        lo, hi = (lo, mid) if n < n_target else (mid, hi)
    return math.sqrt(lo * hi)


def worker(dx: float, geometry: str, sim_time: float) -> dict:
    """Runs inside the child process: times compile and steady stepping."""
    import resource
    import time

    import numba

    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config

    cfg = load_config(EXAMPLE, overrides={**GEOMETRY[geometry], "scene.dx": dx,
                                          "run.progress": False})
    t0 = time.perf_counter()
    sim = assemble(cfg)
    scheme = sim.scheme
    scheme.initialise()
    scheme.step(scheme.time_step())
    compile_s = time.perf_counter() - t0
    steps, t_sim = 0, 0.0
    t1 = time.perf_counter()
    while t_sim < sim_time:
        dt = scheme.time_step()
        scheme.step(dt)
        t_sim += dt
        steps += 1
    wall = time.perf_counter() - t1
    n = len(sim.particles)
    return {"particles": n, "threads": numba.get_num_threads(), "steps": steps,
            "mean_dt": t_sim / steps, "wall_s": wall, "compile_s": compile_s,
            "particle_steps_per_s": n * steps / wall, "sim_s_per_wall_s": t_sim / wall,
            "neighbor_builds": sim.neighbors.builds,
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4000, 12000, 50000])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--sim-time", type=float, default=0.05, help="simulated s per run")
    ap.add_argument("--geometry", choices=sorted(GEOMETRY), default="pysph")
    ap.add_argument("--worker", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(float(args.worker[0]), args.worker[1], float(args.worker[2]))))
        return
    rows = []
    header = (f"{'particles':>9} {'thr':>3} {'steps':>6} {'mean dt':>9} {'wall s':>7} "
              f"{'compile s':>9} {'Mpart-steps/s':>13} {'sim s/wall s':>12} {'peak MB':>7}")
    print(f"WCSPH dam break ({args.geometry} geometry), {args.sim_time} s simulated per run")
    print(header)
    for size in args.sizes:
        dx = dx_for(size, args.geometry)
        for threads in args.threads:
            env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
            out = subprocess.run([sys.executable, __file__, "--worker", str(dx), args.geometry,
                                  str(args.sim_time)], env=env, capture_output=True,
                                 text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(r)
            print(f"{r['particles']:>9} {r['threads']:>3} {r['steps']:>6} {r['mean_dt']:>9.2e} "
                  f"{r['wall_s']:>7.2f} {r['compile_s']:>9.2f} "
                  f"{r['particle_steps_per_s'] / 1e6:>13.2f} {r['sim_s_per_wall_s']:>12.4f} "
                  f"{r['peak_mb']:>7.0f}")
    by = {(r["particles"], r["threads"]): r for r in rows}
    print("\nratios")
    for size in sorted({r["particles"] for r in rows}):
        if (size, 1) in by and (size, 2) in by:
            ratio = by[(size, 2)]["particle_steps_per_s"] / by[(size, 1)]["particle_steps_per_s"]
            print(f"  {size} particles: 2 threads / 1 thread = {ratio:.2f}")
    if args.geometry == "pysph":
        print("  against PySPH: python benchmarks/bench_anchors.py wcsph (side by side, "
              "alternated, with the load of each run)")


if __name__ == "__main__":
    main()

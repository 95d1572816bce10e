"""What the rheology library costs: particle-steps per second of the dam break
(examples/dam_break.toml, reduced end time), each configuration in its own subprocess.

1. Newtonian water with every plugin loaded, against the same run with the five
   non-Newtonian rheologies blocked (``SPHKIT_BLOCK_PLUGINS``): a Newtonian scene must not pay
   for non-Newtonian machinery (the ratio should be 1 within timing noise).
2. A Carreau-Yasuda "water" (mu_0 = 1e-3 Pa s, so the time step and the flow stay those of the
   Newtonian run) against the Newtonian one: the price of the strain-rate and viscosity stage.

Compile time is reported separately: each configuration runs twice in fresh processes that
share a new, empty numba cache directory ("cold": compiles and writes the cache; "warm":
should load it). Within a process the first short run (``max_steps`` = 3) pays for
compilation or cache loading; the timed runs that follow use the compiled loops.

Usage::

    python benchmarks/bench_rheology.py                 # end_time 0.05 s, 3 timed repeats
    python benchmarks/bench_rheology.py --end-time 0.1 --repeats 5 --threads 2

Numbers are machine- and load-dependent; compare ratios measured in one invocation. Never
turned into timed assertions in tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DAM_BREAK = ROOT / "examples" / "dam_break.toml"
NON_NEWTONIAN = ("carreau_yasuda", "cross", "bingham", "herschel_bulkley", "power_law")
BLOCK = ",".join(f"rheology:{name}" for name in NON_NEWTONIAN)
CARREAU_WATER = {"model": "carreau_yasuda", "mu_0": 1.0e-3, "mu_inf": 1.0e-4,
                 "lambda": 1.0, "n": 0.5}

CONFIGS = {
    "newtonian, all plugins": ({}, {}),
    "newtonian, non-Newtonian blocked": ({"SPHKIT_BLOCK_PLUGINS": BLOCK}, {}),
    "carreau_yasuda": ({}, {"materials.water.rheology": CARREAU_WATER}),
}


# -- worker (runs in the subprocess) -----------------------------------------------------------
def worker(spec: dict) -> dict:
    """Time one configuration: import, assemble, a 3-step warm-up run, then timed runs."""
    t0 = time.perf_counter()
    import numba

    from sphkit.engine.assembly import assemble, plan
    from sphkit.engine.config import load_config
    from sphkit.engine.registry import get_registry
    from sphkit.engine.runner import run_simulation

    t_import = time.perf_counter() - t0
    overrides = {"run.end_time": spec["end_time"], "run.output_interval": spec["end_time"],
                 "run.progress": False, **spec["overrides"]}
    cfg = load_config(DAM_BREAK, overrides=overrides)
    stages = [s.name for s in plan(cfg).stages]
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        sim = assemble(cfg.with_overrides({"run.max_steps": 3}))
        run_simulation(sim, Path(tmp) / "warmup.nc", progress=False)
        t_first = time.perf_counter() - t1
        rates, walls, steps = [], [], 0
        for k in range(spec["repeats"]):
            sim = assemble(cfg)
            t2 = time.perf_counter()
            run_simulation(sim, Path(tmp) / f"run{k}.nc", progress=False)
            wall = time.perf_counter() - t2
            steps = sim.step
            walls.append(wall)
            rates.append(len(sim.particles) * sim.step / wall)
    return {"import_s": t_import, "first_run_s": t_first, "rates": rates, "walls": walls,
            "steps": steps, "particles": len(sim.particles), "threads": numba.get_num_threads(),
            "stages": stages,
            "rheologies": get_registry().names("rheology")}


# -- driver ------------------------------------------------------------------------------------
def run_config(env_extra: dict, overrides: dict, args, cache_dir: str) -> dict:
    env = dict(os.environ)
    env.update(env_extra)
    env["NUMBA_CACHE_DIR"] = cache_dir
    env["SPHKIT_NUMBA_CACHE"] = "1"
    if args.threads:
        env["NUMBA_NUM_THREADS"] = str(args.threads)
    spec = {"end_time": args.end_time, "repeats": args.repeats, "overrides": overrides}
    proc = subprocess.run([sys.executable, __file__, "--worker", json.dumps(spec)], env=env,
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"worker failed ({env_extra}, {overrides}):\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--end-time", type=float, default=0.05,
                    help="simulated time of each timed run, s (dam_break.toml has 0.4)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per process")
    ap.add_argument("--threads", type=int, default=0,
                    help="NUMBA_NUM_THREADS for the workers (0: numba's default)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker))))
        return 0
    results: dict[str, dict[str, dict]] = {}
    for name, (env_extra, overrides) in CONFIGS.items():
        with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
            cold = run_config(env_extra, overrides, args, cache)
            warm = run_config(env_extra, overrides, args, cache)
        results[name] = {"cold": cold, "warm": warm}
        best = max(cold["rates"] + warm["rates"])
        print(f"{name:34s} {best:12.4g} particle-steps/s  (first run: cold "
              f"{cold['first_run_s']:.2f} s, warm {warm['first_run_s']:.2f} s; import "
              f"{warm['import_s']:.2f} s)", flush=True)
    base = results["newtonian, all plugins"]
    info = base["warm"]
    print(f"\ndam break: {info['particles']} particles, {info['steps']} steps per timed run "
          f"(end_time {args.end_time} s), {info['threads']} numba threads, best of "
          f"{2 * args.repeats} runs in 2 processes per configuration")
    print(f"registered rheologies: all plugins {len(base['warm']['rheologies'])}, blocked "
          f"{len(results['newtonian, non-Newtonian blocked']['warm']['rheologies'])}")
    print("stages, Newtonian:      " + " | ".join(info["stages"]))
    print("stages, Carreau-Yasuda: " + " | ".join(results["carreau_yasuda"]["warm"]["stages"]))

    def best(name: str) -> float:
        r = results[name]
        return max(r["cold"]["rates"] + r["warm"]["rates"])

    def median(name: str) -> float:
        import statistics

        r = results[name]
        return statistics.median(r["cold"]["rates"] + r["warm"]["rates"])

    print("\nratios (particle-steps per second; best / median of the timed runs):")
    for label, a, b in (
            ("newtonian loaded / newtonian blocked", "newtonian, all plugins",
             "newtonian, non-Newtonian blocked"),
            ("carreau_yasuda / newtonian", "carreau_yasuda", "newtonian, all plugins")):
        print(f"  {label:38s} {best(a) / best(b):.3f} / {median(a) / median(b):.3f}")
    print("\ncompile (first 3-step run in a process, s): cold cache -> warm cache")
    for name, r in results.items():
        c, w = r["cold"]["first_run_s"], r["warm"]["first_run_s"]
        print(f"  {name:34s} {c:6.2f} -> {w:6.2f}   (saved by the cache: {c - w:+.2f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

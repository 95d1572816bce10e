"""Start-up, import time and memory of sphkit, each figure from fresh processes.

Usage:  python benchmarks/bench_startup.py [--runs 5] [--empty-runs 3]
                                           [--particles 12000 50000] [--sim-time 0.01]
                                           [--max-other-cores 0.05] [--only import,warm,...]
                                           [--json [FILE]]

Every figure is measured in a child process started for it (``--runs`` of them; the median
and the range are printed), with the load of other processes during that child's life
(busy CPU of the machine from /proc/stat minus the child's own CPU, over its wall time,
benchmarks/anchors/load.py). A run during which other processes used more than
``--max-other-cores`` cores is printed as DISTURBED and left out of the median; when every
run of a figure is disturbed, the median of all of them is printed and marked so (a loaded
machine: not a performance result).

- ``import``: ``import sphkit.api`` and ``import sphkit`` in a fresh interpreter; the time
  inside the child around the import statement (wall, s), the child's whole life (process
  start to exit, s) and its peak resident set (VmHWM, MB; see :func:`peak_mb`).
- ``warm`` / ``empty``: process start to the first step completed, for ``sphkit run`` of the
  WCSPH dam break (examples/dam_break.toml in the geometry and at the spacing of
  benchmarks/bench_wcsph.py for the first ``--particles``, run.max_steps = 1): the CLI's
  own code path (``sphkit.cli.main``), the scheme's ``step`` wrapped to time-stamp the first
  one. ``warm`` after a warm-up run that fills numba's cache; ``empty`` with a new, empty
  ``NUMBA_CACHE_DIR`` for each run (every loop compiled). Also the time to ``main`` (the
  imports of the CLI) and to just before the first step, and the child's CPU seconds
  (``cpu_s``, its whole life: less sensitive than wall time to other processes).
- ``memory``: peak RSS (VmHWM of the child) of the same ``sphkit run`` stepped to
  ``--sim-time`` simulated s with four frames, at each ``--particles``; the RSS just before
  the first step; and the floor: a child that imports what a run imports and builds the
  plugin registry (its RSS then: ``imports_mb``), then imports netCDF4 and loads one cached
  jitted function, which sets up numba's CPU target and LLVM as every run must (its peak
  RSS: the floor, no particles). Bytes per particle: above the floor ((peak - floor) / N,
  which still holds the compiled loops' code) and between the two sizes (the slope of peak
  RSS in N, the per-particle cost proper). The floor child also time-stamps, from process
  start, the end of its imports and registry (``imports_s``), of netCDF4's import
  (``netcdf_s``) and of the first cached loop's load (``life_s``): the fixed part of a warm
  start.

``--json`` writes every run and the summaries (default benchmarks/results/DATE_startup.json),
read by benchmarks/anchors/page.py --startup for docs/benchmarks.md. Linux only (/proc).
A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from anchors.load import machine, read_busy_seconds  # noqa: E402

EXAMPLE = ROOT / "examples" / "dam_break.toml"
#: top-level modules whose presence in a child is recorded (the heavy ones)
WATCHED = ("numba", "scipy", "xarray", "pandas", "netCDF4", "matplotlib", "dask", "yaml",
           "tqdm", "threadpoolctl", "pluggy", "pydantic", "numpy")
FIGURES = ("import", "warm", "empty", "memory")


def rss_mb() -> float:
    """This process's resident set now (VmRSS), MB (2**20 bytes)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def peak_mb() -> float:
    """This process's peak resident set (VmHWM), MB. The child's ru_maxrss would do on an
    exec'd process only if the parent were smaller: Linux keeps ru_maxrss across execve, so
    a child of a large parent reports the parent's peak; VmHWM belongs to the new image."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmHWM in /proc/self/status")


def loaded() -> list[str]:
    """The watched top-level modules this process has imported."""
    return [m for m in WATCHED if m in sys.modules]


# -- the children ------------------------------------------------------------------------------
def worker_import(module: str, t_spawn: float) -> dict:
    """Child: time ``import module``."""
    import importlib

    t_main = time.time()
    t0 = time.perf_counter()
    importlib.import_module(module)
    import_s = time.perf_counter() - t0
    return {"import_s": import_s, "to_main_s": t_main - t_spawn,
            "life_s": time.time() - t_spawn, "peak_mb": peak_mb(), "modules": loaded()}


def worker_floor(t_spawn: float) -> dict:
    """Child: what a WCSPH ``sphkit run`` imports before it makes particles, and the
    registry (``imports_mb``); then netCDF4 and one cached jitted function loaded, which
    sets up numba's CPU target and LLVM, as every run does (``peak_mb``, the floor)."""
    import sphkit.cli  # noqa: F401
    import sphkit.engine.assembly  # noqa: F401
    import sphkit.engine.config  # noqa: F401
    import sphkit.engine.output  # noqa: F401
    import sphkit.engine.runner  # noqa: F401
    from sphkit.engine.registry import get_registry

    get_registry()
    imports_mb, imports_s = rss_mb(), time.time() - t_spawn
    import netCDF4  # noqa: F401 - the writer opens before the first step

    from sphkit.sph.neighbors import min_image

    netcdf_s = time.time() - t_spawn
    min_image(0.0, 0.0)  # one cached loop: numba's CPU target (LLVM) is set up
    return {"imports_s": imports_s, "netcdf_s": netcdf_s, "life_s": time.time() - t_spawn,
            "imports_mb": imports_mb, "peak_mb": peak_mb(), "rss_mb": rss_mb(),
            "modules": loaded()}


def worker_run(dx: float, sim_time: float, max_steps: int, t_spawn: float) -> dict:
    """Child: ``sphkit run`` of the dam break through the CLI, first step time-stamped."""
    sys.path.insert(0, str(HERE))
    t_main = time.time()
    from bench_wcsph import GEOMETRY

    import sphkit.engine.assembly as assembly
    from sphkit.cli import main

    marks: dict[str, float] = {}
    original = assembly.assemble

    def assemble(cfg, **kw):  # noqa: ANN001, ANN202 - benchmark instrumentation
        sim = original(cfg, **kw)
        step = sim.scheme.step

        def first_step(dt: float) -> None:
            if "before" not in marks:
                marks["before"] = time.time()
                marks["rss_before_mb"] = rss_mb()
            step(dt)
            if "after" not in marks:
                marks["after"] = time.time()

        sim.scheme.step = first_step
        marks["particles"] = len(sim.particles)
        return sim

    assembly.assemble = assemble
    sets = {**GEOMETRY["pysph"], "scene.dx": dx, "run.end_time": sim_time,
            "run.output_interval": sim_time / 4, "run.probe_interval": sim_time / 4}
    if max_steps:
        sets["run.max_steps"] = max_steps
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["run", str(EXAMPLE), "-o", str(Path(tmp) / "run.nc"), "--no-progress",
                "--overwrite"]
        for k, v in sets.items():
            argv += ["--set", f"{k}={v!r}"]
        rc = main(argv)
    if rc != 0:
        raise SystemExit(f"sphkit run failed with status {rc}")
    return {"particles": marks["particles"], "to_main_s": t_main - t_spawn,
            "to_step_s": marks["before"] - t_spawn, "first_step_s": marks["after"] - t_spawn,
            "rss_before_step_mb": marks["rss_before_mb"], "peak_mb": peak_mb(),
            "life_s": time.time() - t_spawn, "modules": loaded()}


# -- the parent --------------------------------------------------------------------------------
def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The children's environment: this one without PYTHONDONTWRITEBYTECODE (an installed
    sphkit has its bytecode; without it every child compiles sphkit's sources again, about
    0.5 s), with ``extra``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, **(extra or {})}


def spacings(particles: list[int]) -> dict[int, float]:
    """benchmarks/bench_wcsph.py's spacing for each particle count, found in a child (so
    this process stays small and imports nothing of sphkit)."""
    code = ("import json, sys, warnings; sys.path.insert(0, sys.argv[1]); "
            "warnings.simplefilter('ignore'); from bench_wcsph import dx_for; "
            "print(json.dumps([dx_for(int(n), 'pysph') for n in sys.argv[2:]]))")
    out = subprocess.run([sys.executable, "-c", code, str(HERE), *map(str, particles)],
                         env=child_env(), capture_output=True, text=True, check=True)
    return dict(zip(particles, json.loads(out.stdout.strip().splitlines()[-1]), strict=True))


def child(args: list[str], env: dict[str, str] | None = None) -> dict:
    """Run this script's worker ``args`` in a fresh interpreter; its JSON, its wall and CPU
    seconds and the cores other processes used during its life."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    busy0, t0 = read_busy_seconds(), time.perf_counter()
    t_spawn = time.time()
    out = subprocess.run([sys.executable, __file__, "--worker", *args, repr(t_spawn)],
                         env=child_env(env), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    busy = read_busy_seconds() - busy0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"worker {args} failed:\n{out.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    r.update(wall_s=wall, cpu_s=cpu, other_cores=max(busy - cpu, 0.0) / wall)
    return r


def summary(runs: list[dict], keys: tuple[str, ...], limit: float) -> dict:
    """Median and range of each key over the undisturbed runs (over all of them, flagged,
    when every run was disturbed)."""
    kept = [r for r in runs if r["other_cores"] <= limit]
    use = kept or runs
    out: dict = {"kept": len(kept), "runs": len(runs), "all_disturbed": not kept,
                 "max_other_cores": max(r["other_cores"] for r in runs)}
    for k in keys:
        v = [r[k] for r in use]
        out[k] = {"median": statistics.median(v), "min": min(v), "max": max(v)}
    return out


def show(label: str, runs: list[dict], keys: tuple[str, ...], limit: float,
         units: dict[str, str]) -> dict:
    """Print each run and the summary; return the summary."""
    for i, r in enumerate(runs):
        flag = "  DISTURBED" if r["other_cores"] > limit else ""
        print(f"  {label} run {i + 1}: " + "  ".join(f"{k} {r[k]:.3f}" for k in keys)
              + f"  other cores {r['other_cores']:.2f}{flag}")
    s = summary(runs, keys, limit)
    note = (f"ALL {s['runs']} RUNS DISTURBED (loaded machine), median of all"
            if s["all_disturbed"] else f"median of {s['kept']} undisturbed of {s['runs']}")
    print(f"  {label}: " + "; ".join(
        f"{k} {s[k]['median']:.3f} {units.get(k, '')} ({s[k]['min']:.3f}-{s[k]['max']:.3f})"
        for k in keys) + f"  [{note}]")
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="children per figure")
    ap.add_argument("--empty-runs", type=int, default=3, help="children with an empty cache")
    ap.add_argument("--particles", type=int, nargs="+", default=[12000, 50000])
    ap.add_argument("--sim-time", type=float, default=0.01, help="simulated s (memory)")
    ap.add_argument("--max-other-cores", type=float, default=0.05)
    ap.add_argument("--only", default=",".join(FIGURES),
                    help=f"comma-separated figures among {', '.join(FIGURES)}")
    ap.add_argument("--json", nargs="?", type=Path, const=Path("auto"))
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        kind, rest = args.worker[0], args.worker[1:]
        t_spawn = float(rest[-1])
        if kind == "import":
            r = worker_import(rest[0], t_spawn)
        elif kind == "floor":
            r = worker_floor(t_spawn)
        else:
            r = worker_run(float(rest[0]), float(rest[1]), int(rest[2]), t_spawn)
        print(json.dumps(r))
        return
    only = set(args.only.split(","))
    unknown = only - set(FIGURES)
    if unknown:
        ap.error(f"--only: unknown figure(s) {sorted(unknown)}; choose among {FIGURES}")
    limit = args.max_other_cores
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "sphkit",
                                 "plugins"], capture_output=True, text=True).stdout.strip())
    dxs = spacings(args.particles)
    result: dict = {"bench": "startup", "date": datetime.date.today().isoformat(),
                    "commit": commit + ("+dirty" if dirty else ""), "machine": machine(),
                    "python": sys.version.split()[0], "max_other_cores": limit,
                    "dx": {str(n): dx for n, dx in dxs.items()}, "sim_time": args.sim_time,
                    "figures": {}}
    print(f"sphkit start-up at {result['commit']}, machine {result['machine']}")
    fig = result["figures"]
    if "import" in only:
        for module in ("sphkit.api", "sphkit"):
            runs = [child(["import", module]) for _ in range(args.runs)]
            fig[f"import {module}"] = {"runs": runs, "summary": show(
                f"import {module}", runs, ("import_s", "life_s", "cpu_s", "peak_mb"), limit,
                {"import_s": "s", "life_s": "s", "cpu_s": "s", "peak_mb": "MB"})}
    n0 = args.particles[0]
    step_keys = ("to_main_s", "to_step_s", "first_step_s", "cpu_s", "peak_mb")
    units = {k: "s" for k in step_keys} | {"peak_mb": "MB"}
    if "warm" in only:
        child(["run", repr(dxs[n0]), "0.01", "1"])  # fills numba's cache
        runs = [child(["run", repr(dxs[n0]), "0.01", "1"]) for _ in range(args.runs)]
        fig["warm"] = {"runs": runs, "summary": show(
            f"warm cache, {runs[0]['particles']} particles", runs, step_keys, limit, units)}
    if "empty" in only:
        runs = []
        for _ in range(args.empty_runs):
            with tempfile.TemporaryDirectory() as cache:
                runs.append(child(["run", repr(dxs[n0]), "0.01", "1"],
                                  env={"NUMBA_CACHE_DIR": cache}))
        fig["empty"] = {"runs": runs, "summary": show(
            f"empty cache, {runs[0]['particles']} particles", runs, step_keys, limit, units)}
    if "memory" in only:
        runs = [child(["floor"]) for _ in range(args.runs)]
        floor = show("floor (imports + registry, then + netCDF4 + numba target)", runs,
                     ("imports_s", "netcdf_s", "life_s", "imports_mb", "peak_mb"), limit,
                     {"imports_s": "s", "netcdf_s": "s", "life_s": "s", "imports_mb": "MB",
                      "peak_mb": "MB"})
        fig["floor"] = {"runs": runs, "summary": floor}
        child(["run", repr(dxs[n0]), "0.01", "1"])  # fills numba's cache
        peaks = {}
        for n in args.particles:
            runs = [child(["run", repr(dxs[n]), repr(args.sim_time), "0"])
                    for _ in range(args.runs)]
            for r in runs:
                r["bytes_per_particle_above_floor"] = (
                    (r["peak_mb"] - floor["peak_mb"]["median"]) * 2**20 / r["particles"])
            s = show(f"memory, {runs[0]['particles']} particles", runs,
                     ("peak_mb", "rss_before_step_mb", "bytes_per_particle_above_floor"),
                     limit, {"peak_mb": "MB", "rss_before_step_mb": "MB",
                             "bytes_per_particle_above_floor": "B"})
            fig[f"memory {n}"] = {"runs": runs, "summary": s}
            peaks[runs[0]["particles"]] = s["peak_mb"]["median"]
        if len(peaks) >= 2:
            (na, pa), (nb, pb) = sorted(peaks.items())[0], sorted(peaks.items())[-1]
            slope = (pb - pa) * 2**20 / (nb - na)
            fig["slope"] = {"bytes_per_particle": slope, "between": [na, nb]}
            print(f"  peak RSS slope between {na} and {nb} particles: {slope:.0f} B a particle")
    if args.json:
        path = args.json
        if path == Path("auto"):
            path = ROOT / "benchmarks" / "results" / f"{result['date']}_startup.json"
        path.write_text(json.dumps(result, indent=1))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()

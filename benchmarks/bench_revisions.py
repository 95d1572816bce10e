"""This tree against another checkout of sphkit, alternated: is a change free of speed cost?

Usage:  python benchmarks/bench_revisions.py BASE_TREE wcsph [--particles 12000] [--threads 1]
        python benchmarks/bench_revisions.py BASE_TREE isph  [--particles 12000] [--threads 2]
        python benchmarks/bench_revisions.py BASE_TREE pairs [--threads 2]
        [--pairs 3] [--sim-time 0.05] [--max-other-cores 0.05] [--json out.json]

BASE_TREE is a git worktree of the revision to compare with, with its own ``.venv`` (``git
worktree add ../base REV && python -m venv ../base/.venv && ../base/.venv/bin/pip install -e
../base``). Each run is a fresh process of that tree's own benchmark worker
(``bench_wcsph.py --worker``, ``bench_isph.py --worker`` or ``bench_pair_loops.py``) on the
same particle spacing; the order alternates pair by pair (this tree first in odd pairs), one
warm-up run per tree fills numba's cache, and a pair in which either run saw more than
``--max-other-cores`` cores of other processes (/proc/stat busy time minus the run's own CPU
time) is printed as DISTURBED and left out of the ratios. Prints each run, then the median and
range of this / base for the figure of the benchmark (particle-steps per second; for
``pairs`` the pairs per second of the number-density loop and the neighbour pass's time).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from anchors.load import machine, read_busy_seconds  # noqa: E402


def _python(tree: Path) -> str:
    exe = tree / ".venv" / "bin" / "python"
    if not exe.exists():
        raise SystemExit(f"{tree} has no .venv/bin/python: make one with "
                         f"python -m venv {tree}/.venv && {tree}/.venv/bin/pip install -e {tree}")
    return str(exe)


def command(tree: Path, bench: str, dx: float, args: argparse.Namespace) -> list[str]:
    """The worker command of ``tree``'s own benchmark script."""
    py, b = _python(tree), tree / "benchmarks"
    if bench == "wcsph":
        return [py, str(b / "bench_wcsph.py"), "--worker", repr(dx), "pysph", repr(args.sim_time)]
    if bench == "isph":
        return [py, str(b / "bench_isph.py"), "--worker", "isph", repr(dx), "pysph",
                repr(args.sim_time), "{}"]
    return [py, str(b / "bench_pair_loops.py"), "--threads", str(args.threads),
            "--repeat", str(args.repeat)]


def figures(bench: str, stdout: str) -> dict[str, float]:
    """The figures of one run: higher is faster for every one of them."""
    if bench in ("wcsph", "isph"):
        r = json.loads(stdout.strip().splitlines()[-1])
        steps = r["steps"] - (1 if bench == "isph" else 0)  # isph counts its timed-apart step
        rate = r.get("particle_steps_per_s") or r["particles"] * steps / r["wall_s"]
        return {"particle_steps_per_s": rate, "sim_s_per_wall_s": r["sim_s_per_wall_s"]}
    m = re.search(r"branch-free\s+[\d.]+ ms\s+([\d.]+) M pairs/s", stdout)
    s = re.search(r"scratch slot\s+([\d.]+) ms", stdout)
    if not (m and s):
        raise RuntimeError(f"cannot read bench_pair_loops.py's output:\n{stdout}")
    return {"density_loop_Mpairs_per_s": float(m[1]), "neighbour_pass_per_s": 1e3 / float(s[1])}


def timed_run(cmd: list[str], threads: int) -> dict:
    """Run ``cmd`` with ``threads`` numba threads; wall, its CPU and the other processes'
    cores over the run."""
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    busy0, t0 = read_busy_seconds(), time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    busy = read_busy_seconds() - busy0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{out.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "other_cores": max(busy - cpu, 0.0) / wall,
            "stdout": out.stdout}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", type=Path, help="worktree of the revision to compare with")
    ap.add_argument("bench", choices=("wcsph", "isph", "pairs"))
    ap.add_argument("--particles", type=int, default=12000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--sim-time", type=float, default=0.05, help="simulated s per run")
    ap.add_argument("--repeat", type=int, default=30, help="best-of repeats (pairs)")
    ap.add_argument("--max-other-cores", type=float, default=0.05)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    trees = {"this": HERE, "base": args.base.resolve()}
    dx = 0.0
    if args.bench != "pairs":
        sys.path.insert(0, str(HERE / "benchmarks"))
        import bench_wcsph

        dx = bench_wcsph.dx_for(args.particles, "pysph")
    commit = {k: subprocess.run(["git", "-C", str(t), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True).stdout.strip()
              for k, t in trees.items()}
    print(f"{args.bench}: this {commit['this']} against base {commit['base']}, "
          f"{args.threads} thread(s), dx = {dx:.5g} m, machine {machine()}")
    for tree in trees.values():  # warm-up: numba's cache of each tree
        timed_run(command(tree, args.bench, dx, args), args.threads)
    rows, ratios = [], {}
    for pair in range(args.pairs):
        order = ("this", "base") if pair % 2 == 0 else ("base", "this")
        runs = {}
        for name in order:
            r = timed_run(command(trees[name], args.bench, dx, args), args.threads)
            r["figures"] = figures(args.bench, r.pop("stdout"))
            runs[name] = r
            print(f"  pair {pair + 1} {name:4s} wall {r['wall_s']:7.2f} s  cpu {r['cpu_s']:7.2f} s"
                  f"  other cores {r['other_cores']:.3f}  "
                  + "  ".join(f"{k} {v:.4g}" for k, v in r["figures"].items()))
        disturbed = max(r["other_cores"] for r in runs.values()) > args.max_other_cores
        if disturbed:
            print(f"  pair {pair + 1} DISTURBED (other cores above {args.max_other_cores}): "
                  "left out")
        else:
            for k in runs["this"]["figures"]:
                ratios.setdefault(k, []).append(runs["this"]["figures"][k]
                                                / runs["base"]["figures"][k])
        rows.append({"pair": pair + 1, "order": order, "runs": runs, "disturbed": disturbed})
    print("this / base (higher is faster):")
    for k, v in ratios.items():
        print(f"  {k}: median {statistics.median(v):.3f}, range {min(v):.3f}-{max(v):.3f} "
              f"over {len(v)} undisturbed pair(s)")
    if not ratios:
        print("  no undisturbed pair: no ratio")
    if args.json:
        args.json.write_text(json.dumps({"bench": args.bench, "commits": commit,
                                         "threads": args.threads, "dx": dx,
                                         "machine": machine(), "pairs": rows,
                                         "ratios": ratios}, indent=1))


if __name__ == "__main__":
    main()

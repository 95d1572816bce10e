"""sphkit beside its anchor, PySPH 1.0b2, on the same dam break: alternated pairs of runs,
each in a fresh process, with the load on the machine during each run.

Usage:
  python benchmarks/bench_anchors.py wcsph --pairs 3 --particles 12000 --threads 1
  python benchmarks/bench_anchors.py isph --pairs 2 --particles 12000 --threads 2
  options: --variants stock equal   --end-time S   --max-other-cores 0.05
           --json results.json      --pysph PYTHON (default: install on demand)
           --sphkit-set KEY=VALUE   (a sphkit config override in every variant, repeatable)

The case is PySPH's stock ``dam_break_2d``: the Koshizuka & Oka column (H = 2 L, tank 4 L)
at L = 1 m, at the spacing that gives about --particles particles (with 4 wall rows, the
anchor's). ``wcsph`` compares sphkit's wcsph with PySPH's WCSPH; ``isph`` compares
isph_three_step with PySPH's SISPH and with its IISPH. Each comparison runs as two variants:
``stock`` (each code's own example settings) and ``equal`` (sphkit given the anchor's kernel,
h/dx, wall rows, CFL factor, and its fixed dt where it has one, as the stock anchor run
reported them). Every difference between the setups that remains is printed with the way it
tilts the figures.

Pairs alternate which code runs first. Each run times its own window (sphkit: the run call
after a warm-up that loads the compiled loops; PySPH: Solver.solve() after its Cython
build) and reports the cores other processes used meanwhile (/proc/stat minus its own
rusage); a pair where either run saw more than --max-other-cores is marked DISTURBED and
left out of the ratios. The JSON (--json) holds the date, commit, machine, every run with its
load and sphkit's per-stage profile; ``python benchmarks/anchors/page.py results.json``
writes docs/benchmarks.md from it. Run it only on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "anchors"))

from load import machine  # noqa: E402
from report import (  # noqa: E402
    MAX_OTHER_CORES,
    differences,
    equal_overrides,
    format_case,
    judge_pair,
    order_of,
    summarise,
)

ANCHORS = {"wcsph": ("wcsph",), "isph": ("sisph", "iisph")}
#: the kernel of each sphkit example (examples/dam_break.toml, dam_break_isph.toml)
SPHKIT_KERNEL = {"wcsph": "wendland_c2", "isph": "cubic_spline"}
#: default simulated time, s: wcsph 0.5 s; isph to T = t sqrt(2 g / L) = 3 at L = 1 m
END_TIME = {"wcsph": 0.5, "isph": 3.0 / math.sqrt(2 * 9.81)}
ANCHOR_HOME = Path(os.environ.get("SPHKIT_ANCHORS", Path.home() / ".cache" / "sphkit-anchors"))


def dx_for(n_target: int, scheme: str, layers: int = 4) -> float:
    """Spacing (m) that gives about n_target particles in the anchors' geometry with
    ``layers`` wall rows (bisection on sphkit's plan, which counts without allocating)."""
    sys.path.insert(0, str(HERE / "anchors"))
    from sphkit_worker import EXAMPLES, GEOMETRY

    from sphkit.engine.assembly import plan
    from sphkit.engine.config import load_config

    lo, hi = 1e-3, 0.5
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        cfg = load_config(EXAMPLES[scheme], overrides={**GEOMETRY, "scene.dx": mid,
                                                       "boundary.layers": layers})
        n = sum(plan(cfg).counts.values())
        lo, hi = (lo, mid) if n < n_target else (mid, hi)
    return math.sqrt(lo * hi)


def parse_set(item: str) -> tuple[str, object]:
    """``KEY=VALUE`` with VALUE read as TOML (a bare word is a string)."""
    import tomllib

    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        raise SystemExit(f"--sphkit-set {item!r}: expected KEY=VALUE, e.g. scheme.cfl=0.3")
    try:
        return key.strip(), tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return key.strip(), value.strip()


def _result(out: str) -> dict:
    for line in reversed(out.splitlines()):
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise RuntimeError(f"no RESULT line in the worker's output:\n{out[-2000:]}")


def run_child(cmd: list[str], env: dict, cwd: Path | None = None) -> dict:
    out = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stderr[-3000:]}")
    return _result(out.stdout)


def sphkit_run(scheme: str, dx: float, end: float, extra: dict, threads: int) -> dict:
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads), "HDF5_USE_FILE_LOCKING": "FALSE"}
    return run_child([sys.executable, str(HERE / "anchors" / "sphkit_worker.py"), scheme,
                      repr(dx), repr(end), json.dumps(extra)], env)


def pysph_python(given: str | None) -> str:
    """PySPH's python: ``given``, else the cached venv (installed on demand)."""
    if given:
        return given
    out = subprocess.run(["bash", str(HERE / "anchors" / "pysph-install.sh")],
                         capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def pysph_run(py: str, scheme: str, dx: float, end: float, threads: int) -> dict:
    home = ANCHOR_HOME / "pysph"
    (home / "work").mkdir(parents=True, exist_ok=True)
    (home / "home").mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "HOME": str(home / "home"), "OMP_NUM_THREADS": str(threads)}
    args = ["--dx", repr(dx), "--tf", repr(end), "--disable-output", "-q", "--scheme", scheme]
    if threads > 1:
        args.append("--openmp")
    return run_child([py, str(HERE / "anchors" / "pysph_worker.py"), "--fix-hm", "--label",
                      f"{scheme}_{threads}", "--", *args], env, cwd=home / "work")


def compare(scheme: str, anchor: str, variant: str, extra: dict, args, dx: float, py: str,
            end: float) -> dict:
    pairs = []
    for i in range(args.pairs):
        runs = {}
        for code in order_of(i):
            runs[code] = (sphkit_run(scheme, dx, end, extra, args.threads) if code == "sphkit"
                          else pysph_run(py, anchor, dx, end, args.threads))
        p = judge_pair(runs["sphkit"], runs["anchor"], args.max_other_cores)
        p["order"] = list(order_of(i))
        pairs.append(p)
    first = pairs[0]
    case = {"label": f"{scheme} vs PySPH {anchor}, {args.threads} thread(s)", "scheme": scheme,
            "anchor": anchor, "variant": variant, "threads": args.threads,
            "sphkit_overrides": extra, "sphkit_setup": first["sphkit"]["settings"],
            "anchor_setup": first["anchor"]["settings"], "pairs": pairs,
            "summary": summarise(pairs),
            "differences": differences(first["sphkit"], first["anchor"])}
    print(format_case(case), flush=True)
    print(_profile_lines(first["sphkit"]), flush=True)
    return case


def _profile_lines(run: dict) -> str:
    sys.path.insert(0, str(ROOT))
    from sphkit.engine.profile import format_profile

    rates = ", ".join(f"{r:.1f}" for r in run["steps_per_rebuild_thirds"])
    return (format_profile(run["profile"]) + "\n  steps per neighbour rebuild in the first, "
            f"middle and last third of the run: {rates}")


def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scheme", choices=sorted(ANCHORS))
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--particles", type=int, default=12000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variants", nargs="+", choices=("stock", "equal"),
                    default=["stock", "equal"])
    ap.add_argument("--end-time", type=float, help="simulated s (default: wcsph 0.5, isph "
                    "T = 3)")
    ap.add_argument("--max-other-cores", type=float, default=MAX_OTHER_CORES)
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--pysph", help="PySPH's python (default: the cached venv)")
    ap.add_argument("--sphkit-set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a sphkit config key in every variant (TOML value), e.g. "
                         "run.neighbor_skin=0.2; repeatable")
    args = ap.parse_args(argv)
    user = dict(parse_set(item) for item in args.sphkit_set)
    if args.pairs < 1 or args.particles < 100 or args.threads < 1:
        ap.error("--pairs and --threads must be >= 1 and --particles >= 100")
    end = args.end_time or END_TIME[args.scheme]
    dx = dx_for(args.particles, args.scheme)
    py = pysph_python(args.pysph)
    info = {"date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "commit": _commit(), "machine": machine(), "command": sys.argv,
            "scheme": args.scheme, "dx": dx, "end_time": end, "threads": args.threads,
            "max_other_cores": args.max_other_cores, "cases": []}
    print(f"dam break (Koshizuka & Oka column, L = 1 m), dx = {dx:.5g} m, to t = {end:.4g} s, "
          f"{args.threads} thread(s), {args.pairs} pair(s); machine: {info['machine']}")
    for anchor in ANCHORS[args.scheme]:
        stock = None
        for variant in args.variants:
            extra = dict(user)
            if variant == "equal":
                ref = (stock["pairs"][0]["anchor"] if stock else
                       pysph_run(py, anchor, dx, end, args.threads))
                extra = {**equal_overrides(args.scheme, ref, SPHKIT_KERNEL[args.scheme]),
                         **user}
            case = compare(args.scheme, anchor, variant, extra, args, dx, py, end)
            info["cases"].append(case)
            if variant == "stock":
                stock = case
    if args.json:
        args.json.write_text(json.dumps(info, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Peak memory of merging a study and writing its file, against the size of the cases'
particle fields: sphkit's merge before the lazy merge (loaded from git, ``--before REV``)
and now (dask arrays, and the dask-free streamed write).

N case files of the run files' schema: one written by sphkit's own RunWriter (an
assembled, never stepped hydrostatic tank with synthetic frames), copied N - 1 times (or
hard-linked, ``--link``, to save disk). Each merge (``merge_cases`` + ``write_study``) runs
in a child process, whose peak resident set size is printed beside that of a child that
imports the same modules and merges nothing, and beside the bytes of every case's particle
fields (what stacking them in memory takes). The study files of the runs are then compared
variable by variable, one case at a time. A benchmark, not a test: it prints its figures.

Usage::

    python benchmarks/bench_merge_memory.py                  # 100 cases, ~51k particles, 20 frames
    python benchmarks/bench_merge_memory.py --cases 6 --dx 0.02 --frames 10   # a quick look
    python benchmarks/bench_merge_memory.py --methods after-dask after-stream  # skip "before"
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "9930aad"  # the last commit whose merge stacked the particle fields in memory
METHODS = ("baseline", "before", "after-dask", "after-stream")


def write_case(path: Path, dx: float, frames: int) -> tuple[int, int]:
    """A hydrostatic tank (1 m x 0.5 m at spacing ``dx``, m) with ``frames`` synthetic
    frames; returns (particles, bytes of its particle fields on (time, particle))."""
    import numpy as np

    from sphkit.api.particles import FLUID
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.output import RunWriter

    cfg = load_config(ROOT / "examples" / "hydrostatic_tank.toml",
                      overrides={"scene.dx": dx, "run.progress": False})
    sim = assemble(cfg)
    ps = sim.particles
    fluid = ps.kind == FLUID
    x0 = ps.pos.copy()
    rng = np.random.default_rng(0)
    w = RunWriter(path, sim)
    for k in range(frames):
        sim.t = 0.01 * k
        ps.pos[fluid] = x0[fluid] + [0.001 * np.sin(0.1 * k), 0.0]
        ps.vel[fluid] = rng.normal(scale=0.1, size=(int(fluid.sum()), 2))
        ps.p[:] = rng.uniform(0.0, 5000.0, len(ps))
        w.write_frame(sim, {})
    w.close("completed", steps=frames)
    return len(ps), len(ps) * frames * 8 * len(w.frame_vars)


def merge_module(method: str, rev: str) -> types.ModuleType:
    """sphkit.study.merge as it is now, or as it was at ``rev`` (for ``before``)."""
    if method != "before":
        from sphkit.study import merge

        return merge
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:sphkit/study/merge.py"],
                         check=True, capture_output=True, text=True).stdout
    mod = types.ModuleType("sphkit_study_merge_before")
    exec(compile(src, f"{rev}:sphkit/study/merge.py", "exec"), mod.__dict__)
    return mod


def study_of(d: Path):
    """The study and its case results saved by the parent in ``d/cases.json``."""
    from sphkit.study.result import CaseResult
    from sphkit.study.spec import study_from_dict

    saved = json.loads((d / "cases.json").read_text())
    study = study_from_dict({"base": saved["base"], "vary": {"run.end_time": saved["ends"]}},
                            d, output=d / "study.nc")
    results = [CaseResult(c.name, p, "completed", 10, 1.0)
               for c, p in zip(study.cases, saved["paths"], strict=True)]
    return study, results


def merge_child(d: Path, method: str, rev: str) -> None:
    """Merge and write the study of ``d`` with ``method`` (``baseline``: the same imports
    and one case file opened, nothing merged)."""
    import xarray  # noqa: F401

    from sphkit.study import merge as _now  # noqa: F401  (the same imports for every method)

    with contextlib.suppress(ImportError):
        import dask.array  # noqa: F401
    study, results = study_of(d)
    xarray.open_dataset(results[0].path).close()  # netCDF4 and HDF5 loaded, as a merge has
    if method == "baseline":
        return
    mod = merge_module(method, rev)
    out = d / f"{method}.nc"
    kw = {} if method == "before" else {"dask": method == "after-dask"}
    ds = mod.merge_cases(study, results, **kw)
    mod.write_study(ds, out, overwrite=True)
    ds.close()


def peak_rss(cmd: list[str]) -> tuple[int, float]:
    """Run ``cmd``; return its peak resident set size (bytes) and wall time (s)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    _, status, usage = os.wait4(proc.pid, 0)
    if os.waitstatus_to_exitcode(status):
        raise SystemExit(f"{' '.join(cmd)} failed with status {status}")
    return usage.ru_maxrss * 1024, time.perf_counter() - t0  # ru_maxrss is in KiB on Linux


def same_files(a: Path, b: Path) -> str:
    """'identical' if the two study files hold the same variables with the same values
    (NaN equal to NaN), read one case at a time; else what differs."""
    import numpy as np
    import xarray as xr

    with xr.open_dataset(a) as x, xr.open_dataset(b) as y:
        if set(x.variables) != set(y.variables):
            return f"variables differ: {sorted(set(x.variables) ^ set(y.variables))}"
        if x.attrs != y.attrs:
            return "global attributes differ"
        for name in x.variables:
            if x[name].attrs != y[name].attrs or x[name].dims != y[name].dims:
                return f"{name}: attributes or dims differ"
            for i in range(x.sizes["case"]) if "case" in x[name].dims else [None]:
                u = (x[name] if i is None else x[name].isel(case=i)).values
                v = (y[name] if i is None else y[name].isel(case=i)).values
                if not np.array_equal(u, v, equal_nan=u.dtype.kind == "f"):
                    return f"{name}: values differ (case {i})"
    return "identical"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--dx", type=float, default=0.0032, help="spacing, m (0.0032: ~51k)")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--methods", nargs="+", choices=METHODS[1:], default=list(METHODS[1:]))
    ap.add_argument("--before", default=BEFORE, metavar="REV",
                    help=f"git revision of the merge before (default {BEFORE})")
    ap.add_argument("--link", action="store_true", help="hard-link the case files")
    ap.add_argument("--keep", help="directory for the files (default: a temporary one)")
    ap.add_argument("--child", nargs=2, metavar=("DIR", "METHOD"), help=argparse.SUPPRESS)
    ap.add_argument("--write-only", metavar="PATH", help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
    if args.write_only:
        print(*write_case(Path(args.write_only), args.dx, args.frames))
        return
    if args.child:
        merge_child(Path(args.child[0]), args.child[1], args.before)
        return
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(args.keep or tmp)
        d.mkdir(parents=True, exist_ok=True)
        first = d / "case000.nc"
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, __file__, "--dx", str(args.dx), "--frames",
                              str(args.frames), "--write-only", str(first)], check=True,
                             capture_output=True, text=True).stdout.split()
        n, case_bytes = int(out[-2]), int(out[-1])
        paths = [first]
        for k in range(1, args.cases):
            p = d / f"case{k:03d}.nc"
            p.unlink(missing_ok=True)
            (os.link if args.link else shutil.copyfile)(first, p)
            paths.append(p)
        shutil.copyfile(ROOT / "examples" / "hydrostatic_tank.toml", d / "base.toml")
        (d / "cases.json").write_text(json.dumps({
            "base": "base.toml", "paths": [str(p) for p in paths],
            "ends": [1.0 + 0.01 * k for k in range(args.cases)]}))
        total = case_bytes * args.cases
        print(f"{args.cases} cases of {n} particles, {args.frames} frames: "
              f"{first.stat().st_size / 1e6:.0f} MB per case file, particle fields "
              f"{total / 1e6:.0f} MB in all (made in {time.perf_counter() - t0:.0f} s)")
        rss = {}
        for method in ["baseline", *args.methods]:
            rss[method], wall = peak_rss([sys.executable, __file__, "--before", args.before,
                                          "--child", str(d), method])
            extra = rss[method] - rss["baseline"]
            note = "" if method == "baseline" else (
                f"   merge +{extra / 1e6:6.0f} MB = {extra / total:5.2f} x the particle fields")
            print(f"{method:13s} peak RSS {rss[method] / 1e6:7.0f} MB{note}   ({wall:.0f} s)")
        done = [m for m in args.methods if (d / f"{m}.nc").exists()]
        for m in done[1:]:
            print(f"{m} vs {done[0]}: {same_files(d / f'{done[0]}.nc', d / f'{m}.nc')}")


if __name__ == "__main__":
    main()

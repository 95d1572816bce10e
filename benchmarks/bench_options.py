"""What each numerical correction costs: particle-steps per second with and without it.

Usage:  python benchmarks/bench_options.py CASE [CASE ...] [--rounds 3] [--max-other-cores 0.05]
            [--variant CASE:NAME:KEY=VALUE[,KEY=VALUE...]] [--json out.json]
        python benchmarks/bench_options.py --page docs/option_costs.md RESULTS.json [...]
        python benchmarks/bench_options.py --list

A case is an example config at a stated spacing and end time, with a baseline and variants
(:data:`CASES`), each variant the baseline with one correction switched (or several, said in
its name). Every run is a fresh process of this script's worker: it runs the config for 3
steps first (numba's cache is filled by one warm-up round before the timed rounds, so this
only loads compiled code), then times :func:`sphkit.engine.runner.run_simulation` with the
stage profile on, and reports the stepping rate: particles x steps over the wall seconds
after the start-up section (initialise and the first frame are left out: a correction's
one-off set-up is not a per-step cost). In each round the order of the variants rotates,
and each variant's ratio is taken against the baseline run of the same round, so a drift of
the machine over the rounds cancels. A run in which other processes used more than
``--max-other-cores`` cores (/proc/stat busy time minus the run's own CPU time) is printed
as DISTURBED and its round's ratio for that variant is left out.

Output: each run, then per variant the median particle-steps/s and the median and range of
the ratios to the baseline; ``--json`` keeps everything with the machine, date and commit,
and ``--page`` writes the docs page from such files.
"""

from __future__ import annotations

import argparse
import datetime
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from anchors.load import Timed, machine  # noqa: E402

#: each case: the example, the overrides every run of it takes (spacing, end time, one frame),
#: what the case is for, and its variants {name: overrides on top of the case's}. The first
#: variant, ``baseline``, is the example's own settings.
CASES: dict[str, dict] = {
    "wcsph-dam-break": {
        "example": "examples/dam_break.toml",
        "about": "WCSPH dam break, L/48 (4.6k fluid particles), to 0.05 s",
        "set": {"scene.dx": 0.146 / 48, "run.end_time": 0.05},
        "variants": {
            "baseline": {},
            "delta = 0.1 (delta-SPH)": {"scheme.delta": 0.1},
            "gradient_correction": {"scheme.gradient_correction": True},
            "viscous_normalisation": {"scheme.viscous_normalisation": True},
            "initial_mass = density": {"scheme.initial_mass": "density"},
            "artificial_viscosity_walls = false": {"scheme.artificial_viscosity_walls": False},
            "momentum_forms = volume": {"scheme.momentum_forms": "volume"},
            "momentum_forms = weighted": {"scheme.momentum_forms": "weighted"},
        },
    },
    "wcsph-taylor-green": {
        "example": "examples/taylor_green.toml",
        "about": "WCSPH Taylor-Green, L/100 (10k particles), to 0.1 s; the example has "
                 "gradient_correction, viscous_normalisation and shifting_velocity on, "
                 "shifting A = 10",
        "set": {"scene.dx": 0.01, "run.end_time": 0.1},
        "variants": {
            "baseline": {},
            "none of the three": {"scheme.gradient_correction": False,
                                  "scheme.viscous_normalisation": False,
                                  "scheme.shifting_velocity": False},
            "no gradient_correction": {"scheme.gradient_correction": False},
            "no viscous_normalisation": {"scheme.viscous_normalisation": False},
            "no shifting_velocity": {"scheme.shifting_velocity": False},
            "transport_velocity = 1 instead of shifting": {
                "scheme.gradient_correction": False, "scheme.viscous_normalisation": False,
                "scheme.shifting_velocity": False, "scheme.shifting": 0.0,
                "scheme.transport_velocity": 1.0},
        },
    },
    "wcsph-carreau-channel": {
        "example": "examples/poiseuille_carreau.toml",
        "about": "WCSPH Carreau-Yasuda Poiseuille, 80 rows, to 5e-5 s (a rate-dependent "
                 "viscosity, so the strain-rate gradient is computed every step)",
        "set": {"scene.dx": 1.25e-5, "run.end_time": 5.0e-5},
        "variants": {
            "baseline": {},
            "strain_rate_gradient = renormalised": {
                "scheme.strain_rate_gradient": "renormalised"},
            "strain_rate_gradient = renormalised_fluid": {
                "scheme.strain_rate_gradient": "renormalised_fluid"},
            "dummy_particles velocity = linear": {"boundary.velocity": "linear"},
            "viscous_normalisation": {"scheme.viscous_normalisation": True},
        },
    },
    "isph-dam-break": {
        "example": "examples/dam_break_isph.toml",
        "about": "ISPH three-step dam break, L/48, to 0.2 s",
        "set": {"scene.dx": 0.146 / 48, "run.end_time": 0.2},
        "variants": {
            "baseline": {},
            "pressure_gradient = corrected": {"scheme.pressure_gradient": "corrected"},
            "density_filter = 0 (no Shepard filter)": {"scheme.density_filter": 0},
            "density_relaxation = 0": {"scheme.density_relaxation": 0.0},
        },
    },
    "isph-carreau-tank": {
        "example": "examples/hydrostatic_tank_carreau.toml",
        "about": "ISPH three-step Carreau-Yasuda tank at rest, dx = 0.01 m, to 0.1 s (a "
                 "rate-dependent viscosity, so the strain-rate gradient is computed every step)",
        "set": {"scene.dx": 0.01, "run.end_time": 0.1},
        "variants": {
            "baseline": {},
            "strain_rate_gradient = renormalised": {
                "scheme.strain_rate_gradient": "renormalised"},
            "strain_rate_gradient = renormalised_fluid": {
                "scheme.strain_rate_gradient": "renormalised_fluid"},
            "dummy_particles velocity = linear": {"boundary.velocity": "linear"},
        },
    },
}


def worker(example: str, overrides: dict) -> dict:
    """One timed run in this process (the worker side): a 3-step warm-up, then the run."""
    import numba

    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.profile import STARTUP
    from sphkit.engine.runner import run_simulation

    with tempfile.TemporaryDirectory() as tmp:
        common = {"run.progress": False, "run.overwrite": True, **overrides}
        warm = load_config(ROOT / example, overrides={**common, "run.output": f"{tmp}/w.nc",
                                                      "run.max_steps": 3})
        run_simulation(assemble(warm), warm.run.output)
        cfg = load_config(ROOT / example, overrides={
            **common, "run.output": f"{tmp}/run.nc",
            "run.output_interval": overrides.get("run.end_time", 1.0)})
        sim = assemble(cfg)
        with Timed() as timed:
            run_simulation(sim, cfg.run.output, profile=True)
    prof = sim.scheme.profile.summary
    startup = sum(r["seconds"] for r in prof["sections"] if r["name"] == STARTUP)
    stepping = timed.window.wall_s - startup
    n = len(sim.particles)
    return {"particles": n, "steps": sim.step, "threads": numba.get_num_threads(),
            "stepping_s": stepping, "startup_s": startup,
            "particle_steps_per_s": n * sim.step / stepping, **timed.window.as_dict()}


def run_one(example: str, overrides: dict) -> dict:
    """A fresh process of :func:`worker`; its RESULT line, parsed."""
    out = subprocess.run([sys.executable, __file__, "--worker", example, json.dumps(overrides)],
                         capture_output=True, text=True, check=False)
    for line in out.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise SystemExit(f"worker failed ({out.returncode}) for {example} {overrides}:\n"
                     f"{out.stderr[-3000:]}")


def measure(name: str, case: dict, rounds: int, max_other: float) -> dict:
    """The rounds of one case: {variant: [run, ...]} and the per-round ratios."""
    variants = list(case["variants"])
    runs: dict[str, list[dict]] = {v: [] for v in variants}
    for r in range(rounds + 1):  # round 0 fills numba's cache and is not kept
        order = variants[r % len(variants):] + variants[:r % len(variants)]
        for v in order:
            res = run_one(case["example"], {**case["set"], **case["variants"][v]})
            res["round"] = r
            disturbed = res["other_cores"] > max_other
            res["disturbed"] = disturbed
            tag = "warm-up" if r == 0 else ("DISTURBED" if disturbed else "")
            print(f"  {name:<22} round {r} {v:<44} {res['particle_steps_per_s']:10.4g} "
                  f"particle-steps/s  {res['steps']:5d} steps  other cores "
                  f"{res['other_cores']:.3f} {tag}", flush=True)
            if r > 0:
                runs[v].append(res)
    return {"about": case["about"], "example": case["example"], "set": case["set"],
            "variants": {v: case["variants"][v] for v in variants}, "runs": runs}


def summary(result: dict) -> dict[str, dict]:
    """Per variant: median rate over clean runs, and median/min/max of the ratio to the
    baseline of the same round (rounds where either run was disturbed left out). When no
    round of a variant is clean, every round is taken and ``loaded`` says so: a figure of a
    loaded machine, not a performance result."""
    runs = result["runs"]
    out = {}
    for v, rs in runs.items():
        loaded = False
        pairs = [(r, b) for r in rs for b in runs["baseline"] if b["round"] == r["round"]]
        clean = [(r, b) for r, b in pairs if not (r["disturbed"] or b["disturbed"])]
        if not clean:
            clean, loaded = pairs, bool(pairs)
        own = [r for r in rs if not r["disturbed"]] or rs
        ratios = [r["particle_steps_per_s"] / b["particle_steps_per_s"] for r, b in clean]
        nan = float("nan")
        out[v] = {"rate": statistics.median([r["particle_steps_per_s"] for r in own])
                  if own else nan,
                  "particles": rs[0]["particles"] if rs else 0,
                  "steps": statistics.median([r["steps"] for r in rs]) if rs else 0,
                  "ratio": statistics.median(ratios) if ratios else nan,
                  "ratio_min": min(ratios) if ratios else nan,
                  "ratio_max": max(ratios) if ratios else nan,
                  "clean_rounds": 0 if loaded else len(ratios), "loaded": loaded}
    return out


def table(name: str, result: dict) -> list[str]:
    """The markdown table of one case."""
    lines = [f"#### {name}", "", result["about"] + f" (`{result['example']}`).", "",
             "| variant | particle-steps/s | steps | against the baseline (range) | rounds |",
             "|---|---|---|---|---|"]
    for v, s in summary(result).items():
        note = ", loaded machine: every round disturbed" if s["loaded"] else ""
        lines.append(f"| {v} | {s['rate']:.3g} | {s['steps']:.0f} | {s['ratio']:.3f} "
                     f"({s['ratio_min']:.3f}-{s['ratio_max']:.3f}){note} | "
                     f"{s['clean_rounds']} |")
    return lines


def commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


PAGE_HEAD = """# What the corrections cost

Generated by `python benchmarks/bench_options.py --page docs/option_costs.md {files}` from the
result files of `python benchmarks/bench_options.py CASE ... --rounds N --json FILE` (each
file's cases, rounds, machine, date and commit are stated below; where a case was measured
again in a later file, the later figures replace the earlier ones). Every run is a fresh
process; the variants alternate in rotating order over the rounds after a warm-up round; a
ratio is a variant's stepping rate (particle-steps per wall second, start-up left out) over
the baseline's in the same round, the range is over the clean rounds, and rounds in which
another process used more than the file's `--max-other-cores` are left out. Differences of
a few percent are within the run-to-run noise of this machine: read the ranges.

What each option does and why its default is what it is: [schemes/wcsph.md](schemes/wcsph.md),
[schemes/isph.md](schemes/isph.md) and [config.md](config.md).
"""


def page(files: list[str], path: Path) -> None:
    """Write the docs page from result files of ``--json``; a case measured again in a later
    file is shown from the later one only."""
    data = [json.loads(Path(f).read_text()) for f in files]
    latest = {c: k for k, d in enumerate(data) for c in d["results"]}
    lines = PAGE_HEAD.format(files=" ".join(files)).splitlines()
    for k, d in enumerate(data):
        m = d["machine"]
        shown = [c for c in d["results"] if latest[c] == k]
        replaced = [c for c in d["results"] if latest[c] != k]
        lines += ["", f"## {files[k]}", "",
                  f"`python benchmarks/bench_options.py {' '.join(d['cases'])} --rounds "
                  f"{d['rounds']} --max-other-cores {d['max_other_cores']:g}`: "
                  f"{d['date']}, commit {d['commit']}, {m.get('cpu', 'cpu unknown')}, "
                  f"{m.get('cores', '?')} cores, numba threads {d['threads']}; "
                  f"largest load of other processes in a kept run "
                  f"{d['largest_other_cores']:.3f} cores."
                  + (f" Measured again below: {', '.join(replaced)}." if replaced else ""), ""]
        for name in shown:
            lines += table(name, d["results"][name]) + [""]
    path.write_text("\n".join(lines).rstrip() + "\n")
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", help=f"of {', '.join(CASES)}")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--max-other-cores", type=float, default=0.05)
    ap.add_argument("--variant", action="append", default=[],
                    metavar="CASE:NAME:KEY=VALUE[,KEY=VALUE]",
                    help="add a variant (values are JSON, else strings)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--page", type=Path, help="write this docs page from the result files")
    ap.add_argument("--list", action="store_true", help="print the cases and variants")
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print("RESULT " + json.dumps(worker(args.worker[0], json.loads(args.worker[1]))))
        return
    if args.page:
        page(args.cases, args.page)
        return
    cases = {k: {**v, "variants": dict(v["variants"])} for k, v in CASES.items()}
    for spec in args.variant:
        case, vname, sets = spec.split(":", 2)
        if case not in cases:
            raise SystemExit(f"--variant: unknown case {case!r}; the cases are {list(cases)}")
        over = {}
        for item in sets.split(","):
            key, _, value = item.partition("=")
            try:
                over[key] = json.loads(value)
            except json.JSONDecodeError:
                over[key] = value
        cases[case]["variants"][vname] = over
    if args.list or not args.cases:
        for k, c in cases.items():
            print(f"{k}: {c['about']}")
            for v, o in c["variants"].items():
                print(f"    {v}: {o}")
        return
    unknown = [c for c in args.cases if c not in cases]
    if unknown:
        raise SystemExit(f"unknown case(s) {unknown}; the cases are {list(cases)}")
    results = {c: measure(c, cases[c], args.rounds, args.max_other_cores) for c in args.cases}
    kept = [r["other_cores"] for res in results.values() for rs in res["runs"].values()
            for r in rs if not r["disturbed"]]
    for c, res in results.items():
        print("\n".join(table(c, res)))
    if args.json:
        args.json.write_text(json.dumps({
            "cases": args.cases, "rounds": args.rounds, "max_other_cores": args.max_other_cores,
            "date": datetime.date.today().isoformat(), "commit": commit(), "machine": machine(),
            "threads": next(r["threads"] for res in results.values()
                            for rs in res["runs"].values() for r in rs),
            "largest_other_cores": max(kept) if kept else float("nan"),
            "results": results}, indent=1))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

"""Taylor-Green convergence of wcsph: the kinetic-energy error over two decay times at
dx = L/25, L/50, L/100, its observed orders, and (``--long``) the energy and density drift
over ten decay times at L/100 (issue 13, target 1).

    python docs/scripts/taylor_green_convergence.py [--res 25 50 100] [--re 100 1000]
        [--set scheme.shifting=0.0 ...] [--long] [--write]

Runs examples/taylor_green.toml with the given overrides (TOML values). The error of a run
is the largest |E - E_exact| / E_exact over the probe samples in (0, T], E the mean kinetic
energy per unit mass and E_exact = 0.25 exp(-16 pi^2 t / Re)
(:func:`sphkit.reference.analytic.taylor_green_kinetic_energy`); one decay time of the energy
is Re / (16 pi^2) s (U = L = 1). The observed order between successive resolutions is
log2(e_coarse / e_fine). Without ``--write`` it prints the table only; with it, it writes
docs/validation/taylor_green.md, taylor_green.json and taylor_green.png. The L/100 run is
10 000 particles; at Re 1000 two decay times are 12.7 s of flow, the longest runs.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

import sphkit
from sphkit.reference.analytic import taylor_green_kinetic_energy

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "taylor_green.toml"
OUT = ROOT / "docs" / "validation"


def decay_time(re: float) -> float:
    """One e-folding time of the mean kinetic energy, Re / (16 pi^2) s (U = L = 1)."""
    return re / (16.0 * math.pi**2)


def run_case(n: int, re: float, decays: float, tmp: Path, extra: dict) -> dict:
    """One run at dx = 1/n, Reynolds number ``re``, to ``decays`` decay times."""
    end = decays * decay_time(re)
    over = {"scene.dx": 1.0 / n, "run.end_time": end, "run.output_interval": end,
            "run.probe_interval": end / 40, "run.progress": False,
            "materials": [{"name": "fluid", "density": 1.0,
                           "rheology": {"model": "newtonian", "mu": 1.0 / re}}], **extra}
    wall = time.perf_counter()
    ds = sphkit.run(EXAMPLE, overrides=over, output=tmp / f"tg{n}_{re:g}_{decays:g}.nc")
    wall = time.perf_counter() - wall
    t = ds.probe_time.values
    ke = ds.kinetic_energy.values
    exact = taylor_green_kinetic_energy(t, re)
    rel = (ke[1:] - exact[1:]) / exact[1:]
    fluid = ds.kind.values == 0 if ds.kind.dtype.kind in "iu" else ds.kind.values == "fluid"
    rho = ds.rho.isel(time=-1).values[fluid]
    steps = int(ds.attrs["steps"])
    return {"n": n, "re": re, "decays": decays, "end_time": end, "status": ds.attrs["status"],
            "particles": int(fluid.sum()), "steps": steps, "wall_s": wall,
            "particle_steps_per_s": int(fluid.sum()) * steps / wall,
            "error": float(np.max(np.abs(rel))), "final_error": float(rel[-1]),
            "mean_density_drift": float(rho.mean() - 1.0),
            "max_density_error": float(np.max(np.abs(rho - 1.0))),
            "t": t.tolist(), "ke": ke.tolist()}


def orders(cases: list[dict]) -> list[float]:
    """log2(e_coarse / e_fine) between successive resolutions (each a halving of dx)."""
    return [math.log(a["error"] / b["error"]) / math.log(b["n"] / a["n"])
            for a, b in zip(cases[:-1], cases[1:], strict=True)]


def parse_set(items: list[str]) -> dict:
    """``key=value`` pairs, each value read as TOML (``scheme.shifting=0.0``)."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
    return out


def table(results: dict[str, list[dict]]) -> list[str]:
    lines = ["| Re | dx | particles | steps | error over 2 decay times | error at 2 decay times "
             "| observed order | mean density drift | largest density error |",
             "|---|---|---|---|---|---|---|---|---|"]
    for re, cases in results.items():
        ords = [float("nan"), *orders(cases)]
        for c, o in zip(cases, ords, strict=True):
            order = "" if math.isnan(o) else f"{o:.2f}"
            lines.append(f"| {re} | L/{c['n']} | {c['particles']} | {c['steps']} | "
                         f"{100 * c['error']:.3f} % | {100 * c['final_error']:+.3f} % | {order} "
                         f"| {100 * c['mean_density_drift']:+.4f} % | "
                         f"{100 * c['max_density_error']:.3f} % |")
    return lines


def figure(results: dict[str, list[dict]], long: dict | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncol = 3 if long else 2
    fig, axes = plt.subplots(1, ncol, figsize=(4.2 * ncol, 3.8))
    ax = axes[0]
    for re, cases in results.items():
        ns = np.array([c["n"] for c in cases], float)
        ax.loglog(1.0 / ns, [c["error"] for c in cases], "o-", label=f"Re {re}")
    ns = np.array([25.0, 100.0])
    ref = results[next(iter(results))][0]["error"]
    ax.loglog(1.0 / ns, ref * (25.0 / ns) ** 2, "k--", lw=0.8, label="order 2")
    ax.set(xlabel="dx / L", ylabel="largest |E/E_exact - 1| over 2 decay times")
    ax.legend()
    ax = axes[1]
    for re, cases in results.items():
        for c in cases:
            t = np.array(c["t"][1:])
            ex = taylor_green_kinetic_energy(t, float(re))
            ax.plot(t / decay_time(float(re)), 100 * (np.array(c["ke"][1:]) / ex - 1),
                    label=f"Re {re}, L/{c['n']}")
    ax.set(xlabel="t / decay time", ylabel="E / E_exact - 1 (%)")
    ax.legend(fontsize=7)
    if long:
        ax = axes[2]
        t = np.array(long["t"])
        ax.semilogy(t, long["ke"], label=f"wcsph L/{long['n']}")
        ax.semilogy(t, taylor_green_kinetic_energy(t, long["re"]), "k--", label="exact")
        ax.set(xlabel="t (s)", ylabel="mean kinetic energy (m2 s-2)")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def page(results: dict[str, list[dict]], long: dict | None, settings: dict) -> str:
    lines = ["# Taylor-Green vortex: convergence of wcsph", "",
             "Generated by `python docs/scripts/taylor_green_convergence.py --long --write` "
             "(issue 13, target 1). examples/taylor_green.toml: periodic unit square, U = 1, "
             "Re = U L / nu; overrides: "
             f"`{json.dumps(settings)}`.", "",
             "Error of a run: the largest |E / E_exact - 1| over 40 probe samples in (0, 2 "
             "decay times], E the mean kinetic energy per unit mass and E_exact = 0.25 "
             "exp(-16 pi^2 t / Re); a decay time is Re / (16 pi^2) s. Observed order: "
             "log2 of the ratio of the errors at successive resolutions. Densities at the end "
             "of the run, relative to rho0 = 1.", "", *table(results), "",
             "![Taylor-Green convergence](taylor_green.png)", ""]
    if long:
        lines += ["## Ten decay times", "",
                  f"Re {long['re']:g}, L/{long['n']}, to t = {long['end_time']:.3f} s: the largest "
                  f"|E / E_exact - 1| over the run is {100 * long['error']:.2f} % "
                  f"({100 * long['final_error']:+.2f} % at the end); the mean density drifts "
                  f"{100 * long['mean_density_drift']:+.4f} %, the largest density error is "
                  f"{100 * long['max_density_error']:.3f} %.", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--res", type=int, nargs="+", default=[25, 50, 100])
    ap.add_argument("--re", type=float, nargs="+", default=[100.0])
    ap.add_argument("--set", nargs="*", default=[], help="overrides key=value (TOML values)")
    ap.add_argument("--long", action="store_true", help="also 10 decay times at the finest dx")
    ap.add_argument("--write", action="store_true", help="write the docs page, JSON and PNG")
    args = ap.parse_args()
    extra = parse_set(args.set)
    results: dict[str, list[dict]] = {}
    long = None
    with tempfile.TemporaryDirectory() as tmp:
        for re in args.re:
            cases = []
            for n in args.res:
                c = run_case(n, re, 2.0, Path(tmp), extra)
                cases.append(c)
                print(f"Re {re:g} L/{n}: error {100 * c['error']:.3f} % (end "
                      f"{100 * c['final_error']:+.3f} %), density drift "
                      f"{100 * c['mean_density_drift']:+.4f} %, {c['steps']} steps, "
                      f"{c['particle_steps_per_s']:.3g} particle-steps/s, {c['status']}",
                      flush=True)
            results[f"{re:g}"] = cases
            print(f"Re {re:g} observed orders: " + ", ".join(f"{o:.2f}" for o in orders(cases)),
                  flush=True)
        if args.long:
            long = run_case(args.res[-1], args.re[0], 10.0, Path(tmp), extra)
            print(f"10 decay times, Re {args.re[0]:g} L/{args.res[-1]}: error "
                  f"{100 * long['error']:.2f} %, density drift "
                  f"{100 * long['mean_density_drift']:+.4f} %", flush=True)
    print("\n".join(table(results)))
    if args.write:
        (OUT / "taylor_green.json").write_text(json.dumps(
            {"settings": extra, "results": results, "long": long}, indent=1))
        figure(results, long, OUT / "taylor_green.png")
        (OUT / "taylor_green.md").write_text(page(results, long, extra))


if __name__ == "__main__":
    main()

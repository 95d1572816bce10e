"""Taylor-Green convergence of wcsph: the kinetic-energy error over two decay times at
dx = L/25, L/50, L/100, its observed orders, and (``--long``) the energy and density drift
over ten decay times at L/100 (issue 13, target 1).

    python docs/scripts/taylor_green_convergence.py [--res 25 50 100] [--re 100 1000]
        [--set scheme.shifting=0.0 ...] [--long | --only-long] [--long-res N] [--cache DIR]
        [--write]

Runs examples/taylor_green.toml with the given overrides (TOML values). The error of a run
is the largest |E - E_exact| / E_exact over the probe samples in (0, T], E the mean kinetic
energy per unit mass and E_exact = 0.25 exp(-16 pi^2 t / Re)
(:func:`sphkit.reference.analytic.taylor_green_kinetic_energy`); one decay time of the energy
is Re / (16 pi^2) s (U = L = 1). The observed order between successive resolutions is
log2(e_coarse / e_fine). ``--cache DIR`` keeps each finished run there and reuses it, so
the runs can be spread over several invocations (one per resolution, say) before one with
``--write``. Without ``--write`` it prints the table only; with it, it writes
docs/validation/taylor_green.md, taylor_green.json and taylor_green.png. The L/100 run is
10 000 particles; at Re 1000 two decay times are 12.7 s of flow, the longest runs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

import sphkit
from sphkit.api.errors import InstabilityError
from sphkit.reference.analytic import taylor_green_kinetic_energy

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "taylor_green.toml"
OUT = ROOT / "docs" / "validation"


def decay_time(re: float) -> float:
    """One e-folding time of the mean kinetic energy, Re / (16 pi^2) s (U = L = 1)."""
    return re / (16.0 * math.pi**2)


def cached_case(n: int, re: float, decays: float, tmp: Path, extra: dict,
                cache: Path | None) -> dict:
    """:func:`run_case`, or its result stored in ``cache`` by an earlier invocation with the
    same resolution, Reynolds number, duration, overrides and example file (so the runs of
    one page can be made by several processes; the page is written from the same results)."""
    if cache is None:
        return run_case(n, re, decays, tmp, extra)
    key = json.dumps([n, re, decays, extra, EXAMPLE.read_text()], sort_keys=True)
    name = f"tg_{n}_{re:g}_{decays:g}_{hashlib.sha256(key.encode()).hexdigest()[:12]}.json"
    path = cache / name
    if path.exists():
        return json.loads(path.read_text())
    c = run_case(n, re, decays, tmp, extra)
    cache.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(c))
    return c


def run_case(n: int, re: float, decays: float, tmp: Path, extra: dict) -> dict:
    """One run at dx = 1/n, Reynolds number ``re``, to ``decays`` decay times."""
    end = decays * decay_time(re)
    over = {"scene.dx": 1.0 / n, "run.end_time": end, "run.output_interval": end,
            "run.probe_interval": end / 40, "run.progress": False,
            "materials": [{"name": "fluid", "density": 1.0,
                           "rheology": {"model": "newtonian", "mu": 1.0 / re}}], **extra}
    wall = time.perf_counter()
    try:
        ds = sphkit.run(EXAMPLE, overrides=over, output=tmp / f"tg{n}_{re:g}_{decays:g}.nc")
    except InstabilityError as e:  # a result too: the page says where it stopped
        return {"n": n, "re": re, "decays": decays, "end_time": end, "status": "unstable",
                "message": str(e), "particles": n * n, "steps": 0, "wall_s": math.nan,
                "particle_steps_per_s": math.nan, "error": math.nan,
                "final_error": math.nan, "mean_density_drift": math.nan,
                "max_density_error": math.nan, "t": [], "ke": []}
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


def anatomy_case(n: int, re: float, tmp: Path, extra: dict, cache: Path | None) -> dict:
    """Where the error of the run at dx = 1/n comes from, at 20 frames over two decay times:
    E / E_exact - 1 (the page's error) split into E / E_q - 1, the particles' velocities
    against the exact field at their own positions (E_q = sum m |u_exact(x_a, t)|^2 / 2 /
    sum m), and E_q / E_exact - 1, the quadrature of the exact field on the particle
    arrangement; and the mass-weighted L2 velocity error against u_exact(x_a, t)."""
    key = json.dumps(["anatomy", n, re, extra, EXAMPLE.read_text()], sort_keys=True)
    path = None
    if cache is not None:
        path = cache / f"tg_anatomy_{n}_{re:g}_{hashlib.sha256(key.encode()).hexdigest()[:12]}.json"
        if path.exists():
            return json.loads(path.read_text())
    end = 2.0 * decay_time(re)
    over = {"scene.dx": 1.0 / n, "run.end_time": end, "run.output_interval": end / 20,
            "run.progress": False,
            "materials": [{"name": "fluid", "density": 1.0,
                           "rheology": {"model": "newtonian", "mu": 1.0 / re}}], **extra}
    ds = sphkit.run(EXAMPLE, overrides=over, output=tmp / f"anatomy{n}_{re:g}.nc")
    fluid = ds.kind.values == 0 if ds.kind.dtype.kind in "iu" else ds.kind.values == "fluid"
    m = ds.mass.values[fluid]
    k = 2 * math.pi
    rows = []
    for i in range(ds.sizes["time"]):
        f = ds.isel(time=i)
        t = float(f.time)
        x, y = f.x.values[fluid], f.y.values[fluid]
        u, v = f.u.values[fluid], f.v.values[fluid]
        decay = math.exp(-8 * math.pi**2 * t / re)  # U = L = 1
        ue, ve = -np.cos(k * x) * np.sin(k * y) * decay, np.sin(k * x) * np.cos(k * y) * decay
        e = float(np.sum(m * (u * u + v * v)))
        eq = float(np.sum(m * (ue * ue + ve * ve)))
        exact = 2.0 * float(m.sum()) * float(taylor_green_kinetic_energy(np.array([t]), re)[0])
        l2 = math.sqrt(float(np.sum(m * ((u - ue) ** 2 + (v - ve) ** 2))) / eq)
        rows.append({"t": t, "error": e / exact - 1.0, "velocity": e / eq - 1.0,
                     "quadrature": eq / exact - 1.0, "l2_velocity": l2})
    out = {"n": n, "re": re, "rows": rows}
    if path is not None:
        cache.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(out))
    return out


def anatomy_lines(a: dict) -> list[str]:
    lines = [f"## Where the error comes from (Re {a['re']:g}, L/{a['n']})", "",
             "E / E_exact - 1 is the product of two parts: the particles' velocities against "
             "the exact field at their own positions (E / E_q - 1, E_q the energy of "
             "u_exact(x_a, t) on the particles) and the quadrature of the exact field on the "
             "particle arrangement (E_q / E_exact - 1); L2 is the mass-weighted velocity error "
             "|u - u_exact(x_a, t)| / |u_exact(x_a, t)|.", "",
             "| t (s) | E / E_exact - 1 | E / E_q - 1 | E_q / E_exact - 1 | L2 velocity |",
             "|---|---|---|---|---|"]
    for r in a["rows"][1::2]:
        lines.append(f"| {r['t']:.3f} | {100 * r['error']:+.3f} % | {100 * r['velocity']:+.3f} % "
                     f"| {100 * r['quadrature']:+.3f} % | {100 * r['l2_velocity']:.3f} % |")
    return [*lines, ""]


def orders(cases: list[dict]) -> list[float]:
    """log2(e_coarse / e_fine) between successive resolutions (each a halving of dx)."""
    return [math.log(a["error"] / b["error"]) / math.log(b["n"] / a["n"])
            if a["status"] != "unstable" and b["status"] != "unstable" else math.nan
            for a, b in zip(cases[:-1], cases[1:], strict=True)]


#: the corrections whose cost ``--cost`` measures, each against the example without all
#: three of its corrections ("none")
COST_VARIANTS = {
    "none": {"scheme.gradient_correction": False, "scheme.viscous_normalisation": False,
             "scheme.shifting_velocity": False},
    "gradient_correction": {"scheme.gradient_correction": True,
                            "scheme.viscous_normalisation": False,
                            "scheme.shifting_velocity": False},
    "viscous_normalisation": {"scheme.gradient_correction": False,
                              "scheme.viscous_normalisation": True,
                              "scheme.shifting_velocity": False},
    "shifting_velocity": {"scheme.gradient_correction": False,
                          "scheme.viscous_normalisation": False,
                          "scheme.shifting_velocity": True},
    "all three (the example)": {},
    "transport_velocity 1, no shifting": {
        "scheme.gradient_correction": False, "scheme.viscous_normalisation": False,
        "scheme.shifting_velocity": False, "scheme.shifting": 0.0,
        "scheme.transport_velocity": 1.0},
}


def cost(n: int, end: float, rounds: int, tmp: Path) -> dict[str, list[float]]:
    """Particle-steps per wall second of each :data:`COST_VARIANTS` at dx = 1/n to ``end`` s,
    the variants alternated ``rounds`` times after one warm-up round (compilation)."""
    out: dict[str, list[float]] = {k: [] for k in COST_VARIANTS}
    for r in range(rounds + 1):
        for name, over in COST_VARIANTS.items():
            ds = sphkit.run(EXAMPLE, output=tmp / "cost.nc", overrides={
                "scene.dx": 1.0 / n, "run.end_time": end, "run.output_interval": end,
                "run.progress": False, **over})
            rate = ds.sizes["particle"] * int(ds.attrs["steps"]) / float(ds.attrs["wall_time"])
            if r > 0:
                out[name].append(rate)
    return out


def lattice_viscosity_bias(n: int, h_over_dx: float = 1.5,
                           eta: float = 0.1) -> tuple[float, float]:
    """Relative error of the effective viscosity that the viscous term (21) gives the
    Taylor-Green mode on the undisturbed lattice at dx = 1/n (Wendland C2), plain and divided
    by its Laplacian moment (``viscous_normalisation``): the eigenvalue
    sum_b V K_b (1 - cos(k x_b) cos(k y_b)) / nu over the lattice neighbours, against -2 k^2."""
    from sphkit.engine.registry import get_registry
    from sphkit.sph import terms
    from sphkit.sph.kernel_ops import kernel_ops

    ops = kernel_ops(get_registry().get("kernel", "wendland_c2"))
    dx = 1.0 / n
    h = h_over_dx * dx
    g = np.arange(-4, 5) * dx
    d = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    r = np.hypot(d[:, 0], d[:, 1])
    keep = (r > 0) & (r < 2 * h)
    d, r = d[keep], r[keep]
    rdw = np.array([ops.dwdr(x, h) * x for x in r])
    eta2 = (eta * h) ** 2
    k = 2 * math.pi
    # viscous_mass with rho = 1, m = dx^2, mu_a = mu_b = nu = 1
    kab = 4.0 * dx * dx * 2.0 * rdw / (4.0 * (r * r + eta2))
    lam = float(np.sum(kab * (1.0 - np.cos(k * d[:, 0]) * np.cos(k * d[:, 1]))))
    moment = float(sum(terms.laplacian_moment(dx * dx, a, x * x, eta2)
                       for a, x in zip(rdw, r, strict=True)))
    plain = -lam / (2 * k * k) - 1.0
    return plain, (plain + 1.0) / moment - 1.0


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
            if c["status"] == "unstable":
                at = c["message"].split(", t = ")[1].split(":")[0]
                lines.append(f"| {re} | L/{c['n']} | {c['particles']} | | unstable at t = {at} "
                             "| | | | |")
                continue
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


def verdicts(results: dict[str, list[dict]], long: dict | None) -> list[str]:
    """The page's lines against issue 13's target 1, from the results."""
    lines = ["Against the target (order >= 1.5 over L/25, L/50, L/100 and <= 0.5 % at L/100, "
             "at Re 100 and 1000; ten decay times within 2 % at L/100; density drift <= "
             "0.1 %):", ""]
    for re, cases in results.items():
        bad = [c for c in cases if c["status"] == "unstable"]
        if bad:
            lines.append(f"- Re {re}: not met, unstable at " + ", ".join(
                f"L/{c['n']} (" + c["message"].split(":")[0] + ")" for c in bad) + ".")
            continue
        ords = orders(cases)
        last = cases[-1]
        text = (f"- Re {re}: orders " + ", ".join(f"{o:.2f}" for o in ords)
                + f"; {100 * last['error']:.3f} % at L/{last['n']}")
        met = len(cases) >= 3 and cases[-1]["n"] >= 100 and min(ords) >= 1.5 and (
            last["error"] <= 0.005)
        text += " (met)." if met else " (not met"
        if not met and last["n"] < 100:
            text += f": no run finer than L/{last['n']} on this page"
        lines.append(text + ("" if met else ")."))
    drift = max(abs(c["mean_density_drift"]) for cases in results.values() for c in cases
                if c["status"] != "unstable")
    lines.append(f"- Largest mean density drift over these runs: {100 * drift:.4f} % "
                 f"({'met' if drift <= 1e-3 else 'not met'}).")
    if long:
        ok = long["error"] <= 0.02 and long["n"] >= 100
        lines.append(f"- Ten decay times at L/{long['n']}: {100 * long['error']:.2f} % "
                     f"({'met' if ok else 'not met'}"
                     + ("" if long["n"] >= 100 else "; the target is at L/100") + ").")
    return [*lines, ""]


def page(results: dict[str, list[dict]], long: dict | None, settings: dict,
         command: str, compared: dict | None = None, anatomy: dict | None = None,
         settings_for: dict[float, dict] | None = None) -> str:
    lines = ["# Taylor-Green vortex: convergence of wcsph", "",
             f"Generated by `python docs/scripts/taylor_green_convergence.py {command}` "
             "(issue 13, target 1). examples/taylor_green.toml: periodic unit square, U = 1, "
             "Re = U L / nu; overrides: "
             f"`{json.dumps(settings)}`"
             + "".join(f"; at Re {k:g} also `{json.dumps(v)}`"
                       for k, v in (settings_for or {}).items()) + ".", "",
             "Error of a run: the largest |E / E_exact - 1| over 40 probe samples in (0, 2 "
             "decay times], E the mean kinetic energy per unit mass and E_exact = 0.25 "
             "exp(-16 pi^2 t / Re); a decay time is Re / (16 pi^2) s. Observed order: "
             "log2 of the ratio of the errors at successive resolutions. Densities at the end "
             "of the run, relative to rho0 = 1.", "", *table(results), "",
             "![Taylor-Green convergence](taylor_green.png)", "", *verdicts(results, long),
             "## Why the plain viscous term cannot converge", "",
             "The viscous term (21) with eta = 0.1 h on the undisturbed lattice (Wendland C2, "
             "h = 1.5 dx), its effective viscosity for the Taylor-Green mode against nu; the "
             "energy error after two decay times is about -2 x this (a viscosity 1 % low "
             "leaves 2 % too much energy). Plain, it tends to a floor of -1.5 % (eta and the "
             "lattice sum, both fixed at fixed h / dx); divided by its moment "
             "(`viscous_normalisation`) only the kernel's smoothing error is left, second "
             "order:", "",
             "| dx | plain (21) | normalised |", "|---|---|---|"]
    for n in (25, 50, 100, 200):
        plain, normalised = lattice_viscosity_bias(n)
        lines.append(f"| L/{n} | {100 * plain:+.3f} % | {100 * normalised:+.3f} % |")
    lines.append("")
    if compared:
        lines += ["## The same runs with " + ", ".join(f"`{k} = {v}`" for k, v in
                                                        compared["settings"].items()), "",
                  *table({f"{compared['re']:g}": compared["cases"]}), "",
                  "The weakly-compressible scheme adds an error of order Mach^2 = (U / c0)^2 "
                  "that refinement does not remove: at c0 = 10 U it is a floor of a few "
                  "tenths of a percent of the energy, comparable with the smoothing error at "
                  "L/100, so the order falls off there; at c0 = 20 U (Mach 0.05, the runs "
                  "above) it is four times smaller. The price is twice the steps (the "
                  "acoustic limit binds).", ""]
    if anatomy:
        lines += anatomy_lines(anatomy)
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
    ap.add_argument("--cache", type=Path, default=None,
                    help="directory of finished runs to reuse (and to store new ones in)")
    ap.add_argument("--only-long", action="store_true", help="run the ten decay times only")
    ap.add_argument("--set-for", nargs="*", default=[], metavar="RE=KEY=VALUE",
                    help="an override for the runs at one Reynolds number only, on top of "
                         "--set, e.g. 1000=scheme.delta=0.02")
    ap.add_argument("--res-for", nargs="*", default=[], metavar="RE=N,N",
                    help="other resolutions for one Reynolds number, e.g. 1000=25,50")
    ap.add_argument("--long-res", type=int, default=None,
                    help="resolution n (dx = L/n) of the ten decay times (default: the finest)")
    ap.add_argument("--compare", nargs="*", default=[], metavar="KEY=VALUE",
                    help="also run the first Reynolds number's resolutions with these "
                         "overrides on top of --set, for a second table on the page")
    ap.add_argument("--anatomy", type=int, default=None, metavar="N",
                    help="also split the error of the first Reynolds number's run at L/N "
                         "into its velocity and quadrature parts, 20 frames")
    ap.add_argument("--cost", type=int, default=0, metavar="ROUNDS",
                    help="only measure particle-steps/s of each correction at L/50, alternated")
    args = ap.parse_args()
    if args.cost:
        with tempfile.TemporaryDirectory() as tmp:
            rates = cost(50, 0.05, args.cost, Path(tmp))
        base = float(np.median(rates["none"]))
        for name, r in rates.items():
            med = float(np.median(r))
            print(f"{name}: median {med:.4g} particle-steps/s ({med / base:.2f} x none), "
                  "rounds " + ", ".join(f"{x:.4g}" for x in r))
        return
    extra = parse_set(args.set)
    set_for: dict[float, dict] = {}
    for item in args.set_for:
        re_text, _, kv = item.partition("=")
        set_for.setdefault(float(re_text), {}).update(parse_set([kv]))
    results: dict[str, list[dict]] = {}
    long = None
    with tempfile.TemporaryDirectory() as tmp:
        res_for = {float(k): [int(x) for x in v.split(",")]
                   for k, _, v in (item.partition("=") for item in args.res_for)}
        for re in [] if args.only_long else args.re:
            cases = []
            for n in res_for.get(re, args.res):
                c = cached_case(n, re, 2.0, Path(tmp), {**extra, **set_for.get(re, {})},
                                args.cache)
                cases.append(c)
                print(f"Re {re:g} L/{n}: error {100 * c['error']:.3f} % (end "
                      f"{100 * c['final_error']:+.3f} %), density drift "
                      f"{100 * c['mean_density_drift']:+.4f} %, {c['steps']} steps, "
                      f"{c['particle_steps_per_s']:.3g} particle-steps/s, {c['status']}",
                      flush=True)
            results[f"{re:g}"] = cases
            print(f"Re {re:g} observed orders: " + ", ".join(f"{o:.2f}" for o in orders(cases)),
                  flush=True)
        compared = None
        if args.compare and not args.only_long:
            over = {**extra, **parse_set(args.compare)}
            compared = {"settings": parse_set(args.compare), "re": args.re[0], "cases": [
                cached_case(n, args.re[0], 2.0, Path(tmp), over, args.cache)
                for n in res_for.get(args.re[0], args.res)]}
            print("compared (" + json.dumps(compared["settings"]) + "):\n"
                  + "\n".join(table({f"{args.re[0]:g}": compared["cases"]})), flush=True)
        anatomy = None
        if args.anatomy:
            anatomy = anatomy_case(args.anatomy, args.re[0], Path(tmp), extra, args.cache)
            print("\n".join(anatomy_lines(anatomy)), flush=True)
        if args.long or args.only_long:
            n_long = args.long_res or args.res[-1]
            long = cached_case(n_long, args.re[0], 10.0, Path(tmp), extra, args.cache)
            print(f"10 decay times, Re {args.re[0]:g} L/{n_long}: error "
                  f"{100 * long['error']:.2f} %, density drift "
                  f"{100 * long['mean_density_drift']:+.4f} %", flush=True)
    print("\n".join(table(results)))
    if args.write:
        (OUT / "taylor_green.json").write_text(json.dumps(
            {"settings": extra, "settings_for": {f"{k:g}": v for k, v in set_for.items()},
             "results": results, "long": long, "compared": compared, "anatomy": anatomy},
            indent=1))
        figure(results, long, OUT / "taylor_green.png")
        argv = [a for a in sys.argv[1:]]
        if "--cache" in argv:  # where the runs were kept is not part of the recipe
            k = argv.index("--cache")
            del argv[k:k + 2]
        (OUT / "taylor_green.md").write_text(page(results, long, extra, " ".join(argv),
                                                  compared, anatomy, set_for))


if __name__ == "__main__":
    main()

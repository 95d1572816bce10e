"""Regenerate docs/validation/isph_validation.md (and its figure and JSON): the three-step
ISPH on the dam break (Koshizuka & Oka 1996, Martin & Moyce 1952; the reference paper's
Table 4 statistics), against WCSPH at equal resolution (dt, wall time to T = 3, front
error), the Carreau-Yasuda tank of the paper's Table 6 for 10 s, Newtonian transient
Poiseuille flow against the Morris series, the PPE solvers on one dam-break step, and the
option choices of docs/schemes/isph.md measured on the dam break and the tank.

    python docs/scripts/isph_validation.py [--quick]

About 20 minutes on 2 cores (the 10 s tank dominates); --quick: 2 s of tank, no L/56;
--only-tank-probes regenerates the section of kernel-averaged tank probes per wall treatment
alone (two 2 s runs) and leaves the rest of the page as it is.
Wall times depend on the machine and its load: the page records them as measured.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import sphkit  # noqa: E402
from sphkit.reference import data  # noqa: E402
from sphkit.reference.analytic import poiseuille_newtonian_transient  # noqa: E402
from sphkit.reference.validation import KO, MM, dam_break_front, front_statistics  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "examples"
OUT = ROOT / "docs" / "validation"
L = 0.146
T3 = 3.0 / math.sqrt(2 * 9.81 / L)  # s: T = t sqrt(2 g / L) = 3
STATS = ("r", "MAE", "RMSE", "NSE", "NRMSE")
RESULTS: dict = {}


def fmt(stats: dict[str, float]) -> str:
    return " | ".join(f"{stats[k]:.4f}" for k in STATS)


def run(example: Path, out: Path, **over):
    t0 = time.perf_counter()
    ds = sphkit.run(example, output=out, progress=False, overwrite=True,  # scratch files
                    overrides={"run.progress": False, **over})
    return ds, time.perf_counter() - t0


def dam_break(tmp: Path, example: str, frac: int, **extra):
    return run(EX / example, tmp / f"{example}{frac}{len(extra)}.nc", **{
        "scene.dx": L / frac, "run.end_time": T3 * 1.04, "run.output_interval": 0.01,
        **extra})


def dam_breaks(tmp: Path, fractions: list[int]) -> list[str]:
    lines = ["## Dam break: front against the experiments, ISPH against WCSPH", "",
             "examples/dam_break_isph.toml (cubic spline, h = 1.5 dx, alpha = 0.25, Monaghan "
             "artificial viscosity 0.1 as in the WCSPH example) and examples/dam_break.toml "
             "(WCSPH: wendland_c2, h = 1.3 dx, c0 = 10 sqrt(2 g H), delta-SPH 0.1) at the same "
             "spacing, to T = t sqrt(2 g / L) = 3 (before the surge reaches the far wall). "
             "Statistics of eqs. 53-57 (the paper's Table 4) at the experiments' times; "
             "Z = z / L. Density error: max over fluid particles and output frames of "
             "|rho - rho_0| / rho_0 (continuity density; WCSPH's is its continuity density "
             "too).", "",
             "| scheme | resolution | particles | steps | mean dt (s) | wall s to T = 3 | "
             "max density error | reference | r | MAE | RMSE | NSE | NRMSE |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    trade = []
    for frac in fractions:
        row = {}
        for scheme, example in (("ISPH", "dam_break_isph.toml"), ("WCSPH", "dam_break.toml")):
            ds, wall = dam_break(tmp, example, frac)
            n = ds.sizes["particle"]
            derr = float(ds.density_error.values[1:].max())
            row[scheme] = {"particles": n, "steps": int(ds.attrs["steps"]),
                           "mean_dt": float(ds.attrs["mean_dt"]), "wall_s": wall,
                           "density_error": derr}
            for name, ref in (("Koshizuka & Oka", KO), ("Martin & Moyce", MM)):
                st = front_statistics(ds, ref, t_max=3.0)
                row[scheme][name] = st
                lines.append(f"| {scheme} | L/{frac} | {n} | {ds.attrs['steps']} | "
                             f"{ds.attrs['mean_dt']:.3g} | {wall:.1f} | {derr:.4f} | {name} | "
                             f"{fmt(st)} |")
            T, Z = dam_break_front(ds)
            ax.plot(T, Z, "-" if scheme == "ISPH" else "--", label=f"{scheme}, L/{frac}")
        RESULTS.setdefault("dam_break", {})[f"L/{frac}"] = row
        i, w = row["ISPH"], row["WCSPH"]
        trade.append(f"| L/{frac} | {i['particles']} | {i['mean_dt']:.3g} | {w['mean_dt']:.3g} "
                     f"| {i['mean_dt'] / w['mean_dt']:.1f} | {i['wall_s']:.1f} | "
                     f"{w['wall_s']:.1f} | {w['wall_s'] / i['wall_s']:.2f} | "
                     f"{i['Koshizuka & Oka']['RMSE']:.4f} | {w['Koshizuka & Oka']['RMSE']:.4f} |")
    for ref, marker, label in ((KO, "o", "Koshizuka & Oka 1996"),
                               (MM, "s", "Martin & Moyce 1952")):
        d = data.load(ref)
        ax.plot(d[d.dtype.names[0]], d[d.dtype.names[1]], marker, mfc="none", color="k",
                label=label)
    ax.set_xlim(0, 3.2)
    ax.set_ylim(1, 4.2)
    ax.set_xlabel("T = t sqrt(2g/L)")
    ax.set_ylabel("Z = z / L")
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(OUT / "isph_dam_break_front.png", dpi=110)
    plt.close(fig)
    lines += ["", "![surge front](isph_dam_break_front.png)", "",
              "### The trade: ISPH against WCSPH at equal resolution", "",
              "Wall time includes compilation or cache loading (a few seconds the first time "
              "a loop is used) and the output.", "",
              "| resolution | particles | ISPH dt (s) | WCSPH dt (s) | dt ratio | ISPH wall s "
              "| WCSPH wall s | WCSPH / ISPH wall | ISPH front RMSE (KO) | WCSPH front RMSE (KO) |",
              "|---|---|---|---|---|---|---|---|---|---|", *trade, ""]
    return lines


def tank(tmp: Path, end: float) -> list[str]:
    ds, wall = run(EX / "hydrostatic_tank_carreau.toml", tmp / "tank.nc", **{
        "run.end_time": end, "run.dt": None, "run.output_interval": end / 10,
        "run.probe_interval": 0.02})
    rho, g, H = 800.0, 9.81, 0.5
    fluid = ds.kind.values == "fluid"
    rows = []
    for k in range(len(ds.time)):
        y = ds.y.values[k][fluid]
        p = ds.p.values[k][fluid]
        e = p - rho * g * (H - y)
        A = np.column_stack([np.ones_like(y), y])
        fit = np.linalg.lstsq(A, p, rcond=None)[0]
        rows.append((float(ds.time[k]), float(np.sqrt(np.mean(e**2)) / (rho * g * H)),
                     float(np.abs(e).max() / (rho * g * H)), float(-fit[1] / (rho * g)),
                     float(np.std(p - A @ fit))))
    t = ds.probe_time.values
    speed = ds.max_speed.values
    RESULTS["tank"] = {"end": end, "wall_s": wall, "steps": int(ds.attrs["steps"]),
                       "mean_dt": float(ds.attrs["mean_dt"]), "frames": rows,
                       "max_speed": float(speed.max()),
                       "max_speed_after_0.3s": float(speed[t >= 0.3].max())}
    lines = ["## Hydrostatic tank of Carreau-Yasuda fluid (the paper's Table 6)", "",
             f"examples/hydrostatic_tank_carreau.toml: 2 m x 0.5 m, rho = 800, n = 0.9, "
             f"lambda = 0.036 s, mu_0 = 135, mu_inf = 5 Pa s, dx = 0.018 m, h = 1.5 dx, 3 wall "
             f"rows, P = 0 at the start; {end:g} s with eq. 45's step (mean dt "
             f"{ds.attrs['mean_dt']:.3g} s, {ds.attrs['steps']} steps, {wall:.0f} s wall). The "
             "paper's fixed 1e-5 s is 100 times below this stability limit (alpha h^2 rho / "
             "mu_0) and would take 10^6 steps.", "",
             "Error of p against rho g (H - y) over all fluid particles (in units of rho g H "
             "= 3924 Pa); slope of the least-squares line through p(y) over rho g; noise = "
             "std of p about that line.", "",
             "| t (s) | rms error | max error | slope / (rho g) | noise (Pa) |",
             "|---|---|---|---|---|"]
    for r in rows[1:]:
        lines.append(f"| {r[0]:.2f} | {r[1]:.4f} | {r[2]:.4f} | {r[3]:.4f} | {r[4]:.1f} |")
    lines += ["", f"Largest fluid speed over the run {speed.max():.2e} m/s (the first steps "
              f"from P = 0, when the fluid falls freely until the first solve: about g dt_1 "
              f"= 1.1e-2 m/s at most), after t = 0.3 s {speed[t >= 0.3].max():.2e} m/s. "
              "The bounds the tests defend: in the first second, a pressure error dp over "
              "one spacing drives a Stokes flow u ~ dp dx / mu_0; with the measured noise "
              "(< 10 Pa) that is < 1.3e-3 m/s, and the quick test allows 2e-3 m/s; over the "
              "10 s, 1% of sqrt(g H) = 2.2e-2 m/s, since a slow mode grows after ~3 s "
              "(docs/schemes/isph.md, Known limits). The rms error is dominated by the top "
              "row, held at p = 0 while it sits dx/2 below the surface (rho g dx / 2 = 71 Pa "
              "= 1.8% of rho g H).", ""]
    return lines


POISEUILLE_HEADING = "## Newtonian transient Poiseuille flow (Morris et al. 1997)"


def poiseuille(tmp: Path) -> list[str]:
    lines = [POISEUILLE_HEADING, "",
             "examples/poiseuille.toml with scheme = isph_three_step (closed periodic channel, "
             "no free surface: the pressure level is held at its mean). Max over the "
             "velocity profile of |u - u_Morris| / u_max, u_max = F L^2 / (8 nu).", "",
             "| rows | steps | mean dt (s) | t = 0.2 ms | 0.5 ms | 1 ms | 2 ms | 4 ms | 6 ms |",
             "|---|---|---|---|---|---|---|---|---|"]
    F, nu, width = 10.0, 1.0e-3, 1.0e-3
    for dx in (1.0e-4, 5.0e-5):
        ds, _ = run(EX / "poiseuille.toml", tmp / f"pois{dx}.nc",
                    **{"scheme": {"name": "isph_three_step"}, "scene.dx": dx})
        y = ds.velocity_profile_y.values
        t = ds.probe_time.values
        errs = []
        for when in (2e-4, 5e-4, 1e-3, 2e-3, 4e-3, 6e-3):
            k = int(np.argmin(np.abs(t - when)))
            exact = poiseuille_newtonian_transient(y, float(t[k]), F, nu, width)
            errs.append(float(np.abs(ds.velocity_profile.values[k] - exact).max()
                              / (F * width**2 / (8 * nu))))
        RESULTS.setdefault("poiseuille", {})[f"{round(width / dx)} rows"] = errs
        lines.append(f"| {round(width / dx)} | {ds.attrs['steps']} | {ds.attrs['mean_dt']:.3g} | "
                     + " | ".join(f"{e:.4f}" for e in errs) + " |")
    return [*lines, ""]


def solvers() -> list[str]:
    """The PPE of one step of the L/24 dam break, solved by each solver."""
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit_plugins.schemes.isph_three_step import PPEOptions

    lines = ["## PPE solvers on one dam-break step", ""]
    for frac in (24, 48):
        cfg = load_config(EX / "dam_break_isph.toml", overrides={
            "scene.dx": L / frac, "run.progress": False})
        sim = assemble(cfg)
        sc = sim.scheme
        sc.initialise()
        while sim.t < 0.1:
            dt = sc.time_step()
            sc.step(dt)
            sim.t += dt
        sc.step(sc.time_step())
        ppe, x0 = sc.ppe, sc.ppe_guess
        lines += [f"L/{frac} at t = 0.1 s: {ppe.matrix.shape[0]} unknowns, {ppe.matrix.nnz} "
                  "non-zeros, warm start from the previous step's pressure.", "",
                  "| solver | preconditioner | tolerance | iterations | true residual | ms "
                  "| |p - p_LU| / |p_LU| |", "|---|---|---|---|---|---|---|"]
        # bicgstab with aggregation, jacobi or none is sphkit's compiled iteration;
        # "(scipy)" is scipy's with the same preconditioner
        ref = None
        rows = []
        for solver, pre, tol, backend in [
                ("direct", "none", 1e-4, "numba"), ("bicgstab", "aggregation", 1e-4, "numba"),
                ("bicgstab", "aggregation", 1e-4, "scipy"),
                ("bicgstab", "aggregation", 1e-6, "numba"),
                ("gmres", "aggregation", 1e-4, "numba"), ("bicgstab", "jacobi", 1e-4, "numba"),
                ("bicgstab", "jacobi", 1e-4, "scipy"), ("bicgstab", "jacobi", 1e-6, "numba"),
                ("bicgstab", "none", 1e-4, "numba"), ("gmres", "jacobi", 1e-4, "numba"),
                ("bicgstab", "ilu", 1e-4, "numba"), ("jacobi", "none", 1e-4, "numba"),
                ("jacobi", "none", 1e-6, "numba")]:
            best, x, res = math.inf, None, None
            for _ in range(1 if solver == "jacobi" else 3):
                x = x0.copy()
                t0 = time.perf_counter()
                res = ppe.solve(x, PPEOptions(solver=solver, preconditioner=pre,
                                              tolerance=tol, max_iterations=500000),
                                backend=backend)
                best = min(best, time.perf_counter() - t0)
            if backend == "scipy":
                solver = "bicgstab (scipy)"
            ref = x.copy() if ref is None else ref
            err = float(np.linalg.norm(x - ref) / np.linalg.norm(ref))
            rows.append({"solver": solver, "preconditioner": pre, "tolerance": tol,
                         "iterations": res.iterations, "residual": res.residual,
                         "ms": 1e3 * best, "error": err})
            lines.append(f"| {solver} | {pre} | {tol:g} | {res.iterations} | "
                         f"{res.residual:.1e} | {1e3 * best:.1f} | {err:.1e} |")
        RESULTS.setdefault("solvers", {})[f"L/{frac}"] = rows
        lines.append("")
    return lines


def choices(tmp: Path, quick: bool) -> list[str]:
    """The option choices of docs/schemes/isph.md, each measured against the default."""
    lines = ["## Option choices, measured", "",
             "Dam break at L/24 to T = 3 (front statistics against Koshizuka & Oka, max "
             "density error over frames) and the Carreau tank for 1.5 s (pressure error and "
             "noise, largest speed after 0.3 s), each with one option changed from the "
             "default. A failed run is reported with its error.", "",
             "| variant | KO r | KO NSE | density error | tank rms p error | tank noise (Pa) "
             "| tank speed after 0.3 s (m/s) |", "|---|---|---|---|---|---|---|"]
    variants = [
        ("default", {}),
        ("density = summation, wall_pressure = ppe", {"scheme.density": "summation",
                                                     "scheme.wall_pressure": "ppe"}),
        ("wall_pressure = ppe", {"scheme.wall_pressure": "ppe"}),
        ("free_surface.gradient = fit", {"scheme.free_surface.gradient": "fit"}),
        ("free_surface.gradient = plain", {"scheme.free_surface.gradient": "plain"}),
        ("density_filter = 0", {"scheme.density_filter": 0}),
        ("density_relaxation = 0", {"scheme.density_relaxation": 0.0}),
        ("pressure_gradient = corrected", {"scheme.pressure_gradient": "corrected"}),
        ("free_surface.method = divergence", {"scheme.free_surface.method": "divergence"}),
        ("ppe.tolerance = 1e-6", {"scheme.ppe.tolerance": 1e-6}),
        ("artificial_viscosity = 0 (dam break)", {"scheme.artificial_viscosity": 0.0}),
    ]
    if quick:
        variants = variants[:4]
    for label, over in variants:
        cells = []
        try:
            ds, _ = dam_break(tmp, "dam_break_isph.toml", 24, **over)
            st = front_statistics(ds, KO, t_max=3.0)
            cells += [f"{st['r']:.4f}", f"{st['NSE']:.4f}",
                      f"{float(ds.density_error.values[1:].max()):.4f}"]
        except Exception as exc:  # noqa: BLE001  (the page records failures)
            cells += [f"failed: {type(exc).__name__}", "", ""]
        tank_over = {k: v for k, v in over.items() if "artificial" not in k}
        if "artificial" in label:
            cells += ["", "", ""]
        else:
            try:
                ds, _ = run(EX / "hydrostatic_tank_carreau.toml", tmp / "tankv.nc", **{
                    "run.end_time": 1.5, "run.dt": None, "run.output_interval": 1.5,
                    "run.probe_interval": 0.02, **tank_over})
                fluid = ds.kind.values == "fluid"
                y, p = ds.y.values[-1][fluid], ds.p.values[-1][fluid]
                e = p - 800 * 9.81 * (0.5 - y)
                A = np.column_stack([np.ones_like(y), y])
                fit = np.linalg.lstsq(A, p, rcond=None)[0]
                t = ds.probe_time.values
                cells += [f"{np.sqrt(np.mean(e**2)) / (800 * 9.81 * 0.5):.4f}",
                          f"{np.std(p - A @ fit):.1f}",
                          f"{ds.max_speed.values[t >= 0.3].max():.2e}"]
            except Exception as exc:  # noqa: BLE001
                cells += [f"failed: {type(exc).__name__}", "", ""]
        RESULTS.setdefault("choices", {})[label] = cells
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def speed_accuracy(tmp: Path, quick: bool) -> list[str]:
    """The two knobs that trade ISPH's speed for accuracy, alpha (eq. 45) and the PPE
    tolerance, on the dam break; with the WCSPH runs of the first section, a figure of wall
    time against front error."""
    frac = 24 if quick else 40
    lines = ["## Speed against accuracy", "",
             f"Dam break at L/{frac} to T = 3 with the time-step factor alpha of eq. 45 and "
             "the PPE tolerance varied (every other option the example's). Front RMSE "
             "against Koshizuka & Oka (Z units); density error as above.", "",
             "| alpha | PPE tolerance | steps | mean PPE iterations | wall s | KO NSE | KO RMSE "
             "| max density error |", "|---|---|---|---|---|---|---|---|"]
    points = []
    for alpha in (0.25, 0.35, 0.5):
        for tol in (1e-4, 1e-3):
            try:
                ds, wall = dam_break(tmp, "dam_break_isph.toml", frac, **{
                    "scheme.alpha": alpha, "scheme.ppe.tolerance": tol})
            except Exception as exc:  # noqa: BLE001  (the page records failures)
                lines.append(f"| {alpha} | {tol:g} | failed: {type(exc).__name__} | | | | | |")
                continue
            st = front_statistics(ds, KO, t_max=3.0)
            its = float(np.nanmean(ds.ppe_iterations_mean.values[1:]))
            derr = float(ds.density_error.values[1:].max())
            points.append((wall, st["RMSE"], f"ISPH a={alpha}, tol={tol:g}"))
            RESULTS.setdefault("speed_accuracy", []).append({
                "alpha": alpha, "tolerance": tol, "steps": int(ds.attrs["steps"]),
                "iterations": its, "wall_s": wall, "NSE": st["NSE"], "RMSE": st["RMSE"],
                "density_error": derr})
            lines.append(f"| {alpha} | {tol:g} | {ds.attrs['steps']} | {its:.1f} | "
                         f"{wall:.1f} | {st['NSE']:.4f} | {st['RMSE']:.4f} | {derr:.4f} |")
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for wall, rmse, label in points:
        ax.plot(wall, rmse, "o", label=label)
    for res, row in RESULTS.get("dam_break", {}).items():
        for scheme, marker in (("ISPH", "^"), ("WCSPH", "s")):
            r = row[scheme]
            ax.plot(r["wall_s"], r["Koshizuka & Oka"]["RMSE"], marker, mfc="none", color="k")
            ax.annotate(f"{scheme} {res}", (r["wall_s"], r["Koshizuka & Oka"]["RMSE"]),
                        fontsize="x-small", xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("wall time to T = 3, s")
    ax.set_ylabel("front RMSE against Koshizuka & Oka (Z)")
    ax.legend(fontsize="x-small")
    fig.tight_layout()
    fig.savefig(OUT / "isph_speed_accuracy.png", dpi=110)
    plt.close(fig)
    lines += ["", "![speed against accuracy](isph_speed_accuracy.png)", "",
              "Open markers: the example settings at each resolution of the first section "
              "(ISPH triangles, WCSPH squares). The front error grows with resolution for both "
              "schemes (the fronts converge to a front ahead of the experiments; see "
              "[wcsph.md](wcsph.md)), so along this axis the cheapest run looks best: read the "
              "figure at fixed resolution.", ""]
    return lines


def tank_probes(tmp: Path, end: float = 2.0) -> list[str]:
    """Issue 13 target 4 on the Carreau tank: the kernel-averaged centreline probes with each
    of the scheme's wall treatments (scheme.wall_pressure), against rho g (H - y)."""
    rho, g, H = 800.0, 9.81, 0.5
    scale = rho * g * H
    lines = ["## Hydrostatic tank: kernel-averaged probes, each wall treatment", "",
             f"examples/hydrostatic_tank_carreau.toml for {end:g} s; pressure at five depths "
             "(0.1 H ... 0.9 H) on the centreline (Shepard kernel average of fluid particles, "
             f"time average over {end - 0.5:g}-{end:g} s) and particle noise (rms of p - rho "
             f"g (H - y) over the fluid at {end:g} s), relative to rho g H. An incompressible "
             "scheme's reference is rho g (H - y). Issue 13 target 4: probe error <= 0.005, "
             "noise <= 0.02.", "",
             "| scheme.wall_pressure | probe error at 0.1 H ... 0.9 H | max probe error "
             "| noise |", "|---|---|---|---|"]
    for wall in ("extrapolated", "ppe"):
        ds, _ = run(EX / "hydrostatic_tank_carreau.toml", tmp / f"tankp_{wall}.nc", **{
            "run.end_time": end, "run.dt": None, "run.output_interval": end / 4,
            "run.probe_interval": 0.02, "scheme.wall_pressure": wall})
        late = ds.pressure.sel(probe_time=slice(end - 0.5, end)).mean("probe_time").values
        err = (late - rho * g * (H - ds.pressure_y.values)) / scale
        f = ds.kind.values == "fluid"
        last = ds.isel(time=-1)
        e = last.p.values[f] - rho * g * (H - last.y.values[f])
        noise = float(np.sqrt(np.mean(e**2)) / scale)
        RESULTS.setdefault("tank_probes", {})[wall] = {"probe": err.tolist(), "noise": noise}
        lines.append(f"| {wall} | " + ", ".join(f"{v:+.4f}" for v in err) +
                     f" | {np.abs(err).max():.4f} | {noise:.4f} |")
    lines += ["", "The probes read low at every depth: the free-surface particles are held at "
              "p = 0 (eq. 41) while the top row sits dx / 2 below the surface (rho g dx / 2 = "
              "71 Pa = 1.8 % of rho g H at dx = 0.018 m), and the gradient is a little below "
              "rho g (the slope of the table above, 0.992-0.993 rho g), so the deficit grows "
              "with depth. The target is out of reach of the scheme as it is: the offset is "
              "O(dx) and would need a surface pressure condition that accounts for the half "
              "spacing (not built).", ""]
    return lines


def splice(page: Path, section: list[str], before: str) -> str:
    """The page with its '## ' section of the same heading replaced by ``section`` (or
    ``section`` inserted before the heading ``before`` if the page has none)."""
    old = page.read_text().split("\n")
    if section[0] in old:
        i = old.index(section[0])
        j = next((k for k in range(i + 1, len(old)) if old[k].startswith("## ")), len(old))
    else:
        i = j = old.index(before)
    return "\n".join(old[:i] + section + old[j:])


def main() -> None:
    quick = "--quick" in sys.argv
    t0 = time.perf_counter()
    if "--only-tank-probes" in sys.argv:  # regenerate that section alone
        with tempfile.TemporaryDirectory() as tmpdir:
            section = tank_probes(Path(tmpdir))
        page = OUT / "isph_validation.md"
        page.write_text(splice(page, section, POISEUILLE_HEADING))
        print(f"wrote the tank probes section of {page}")
        return
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        body = dam_breaks(tmp, [24, 40] if quick else [24, 40, 56])
        body += tank(tmp, 2.0 if quick else 10.0)
        body += tank_probes(tmp)
        body += poiseuille(tmp)
        body += solvers()
        body += speed_accuracy(tmp, quick)
        body += choices(tmp, quick)
    head = ["# Three-step ISPH: validation and the trade against WCSPH", "",
            "Generated by `python docs/scripts/isph_validation.py"
            + (" --quick" if quick else "") + f"` in {time.perf_counter() - t0:.0f} s "
            "(2 cores shared with other work: wall times are as measured). The scheme and "
            "its options: [docs/schemes/isph.md](../schemes/isph.md). Tests asserting these "
            "facts: tests/test_isph_validation.py (quick variants in CI, full ones with "
            "`pytest -m slow`).", ""]
    (OUT / "isph_validation.md").write_text("\n".join(head + body))
    (OUT / "isph_validation.json").write_text(json.dumps(RESULTS, indent=1))


if __name__ == "__main__":
    main()

"""Regenerate docs/validation/wcsph.md and its figures: the WCSPH dam break against
Koshizuka & Oka (1996) and Martin & Moyce (1952) at three resolutions, the hydrostatic tank
with each boundary plugin, and the Taylor-Green decay rate at three resolutions.

    python docs/scripts/wcsph_validation.py [--quick]

Takes about 10 minutes on 2 cores (the L/96 dam break dominates); --quick skips L/96 and
dx = 0.01; --only-tank regenerates the hydrostatic tank section alone (six 3 s runs, two at
a time, and the t = 0 balance at three dx) and leaves the rest of the page as it is;
--tank-end=T runs the tanks to T s instead of 3 s (a smoke run, not for the page).
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import sphkit  # noqa: E402
from sphkit.reference import data  # noqa: E402
from sphkit.reference.validation import KO, MM, dam_break_front, front_statistics  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "examples"
OUT = ROOT / "docs" / "validation"
L = 0.146


def fmt(stats: dict[str, float]) -> str:
    return " | ".join(f"{stats[k]:.4f}" for k in ("r", "MAE", "RMSE", "NSE", "NRMSE"))


def dam_breaks(tmp: Path, fractions: list[int]) -> list[str]:
    t_end = 3.2 / math.sqrt(2 * 9.81 / L)
    lines = ["## Dam break (examples/dam_break.toml)", "",
             "Column L = 0.146 m, H = 2L, tank 0.584 m; wendland_c2, h = 1.3 dx, Monaghan alpha "
             "= 0.1, delta-SPH 0.1, c0 = 10 sqrt(2 g H), kick-drift-kick. Front statistics "
             "(eqs. 53-57) at the experiments' times up to T = t sqrt(2g/L) = 3; Z = z/L.", "",
             "| resolution | particles | steps | wall s | reference | r | MAE | RMSE | NSE "
             "| NRMSE |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    fig, ax = plt.subplots(figsize=(6, 4))
    grid = np.linspace(0.0, 3.0, 31)
    fronts = {}
    for frac in fractions:
        ds = sphkit.run(EX / "dam_break.toml", output=tmp / f"db{frac}.nc", progress=False,
                        overrides={"scene.dx": L / frac, "run.end_time": t_end,
                                   "run.output_interval": 0.05})
        n = ds.sizes["particle"]
        for name, ref in (("Koshizuka & Oka 1996", KO), ("Martin & Moyce 1952", MM)):
            st = front_statistics(ds, ref, t_max=3.0)
            lines.append(f"| L/{frac} | {n} | {ds.attrs['steps']} | {ds.attrs['wall_time']:.1f}"
                         f" | {name} | {fmt(st)} |")
        T, Z = dam_break_front(ds)
        fronts[frac] = np.interp(grid, T, Z)
        ax.plot(T, Z, label=f"sphkit WCSPH, L/{frac}")
    for ref, marker, label in ((KO, "o", "Koshizuka & Oka 1996"), (MM, "s", "Martin & Moyce 1952")):
        d = data.load(ref)
        ax.plot(d[d.dtype.names[0]], d[d.dtype.names[1]], marker, mfc="none", label=label)
    ax.set(xlim=(0, 3.2), ylim=(1, 4.2), xlabel="T = t sqrt(2g/L)", ylabel="Z = z/L")
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / "wcsph_dam_break_front.png", dpi=110)
    gaps = [(a, b, float(np.abs(fronts[b] - fronts[a]).max()))
            for a, b in zip(fractions[:-1], fractions[1:], strict=True)]
    gap_text = "; ".join(f"L/{a} to L/{b}: {g:.3f}" for a, b, g in gaps)
    shrinking = all(g2 < g1 for (_, _, g1), (_, _, g2) in zip(gaps[:-1], gaps[1:], strict=False))
    verdict = ("the gap shrinks with each refinement" if shrinking else
               "the gap does not shrink with refinement, so these runs do not show the front "
               "converging by T = 3")
    lines += ["", "![front](wcsph_dam_break_front.png)", "",
              "Largest change of the front Z over T <= 3 between successive resolutions: "
              f"{gap_text} ({verdict}). All fronts run ahead of both experiments, as inviscid "
              "simulations of this case do (the experiments include the gate's opening time "
              "and bed friction), and more so at finer resolution: the agreement at coarse "
              "resolution owes part of its quality to numerical dissipation (Monaghan alpha = "
              "0.1 scales with h). Where the differences come from and which statistics "
              "converge (a mass-quantile front, the pressure on the downstream wall, the "
              "artificial viscosity at walls): "
              "[dam_break_convergence.md](dam_break_convergence.md).", ""]
    return lines


#: the tank runs: boundary, masses label, overrides (every one at alpha = 0.1 for TANK_END)
_REST = {"scheme.initial_mass": "rest"}
_DENSITY = {"scheme.initial_mass": "density"}
_DYNAMIC = {"boundary.name": "dynamic", "boundary.initial_pressure": "extrapolated"}
TANK_RUNS = [
    ("dummy_particles", "rest (before)", {"boundary.name": "dummy_particles", **_REST}),
    ("dummy_particles", "density", {"boundary.name": "dummy_particles", **_DENSITY}),
    ("dynamic", "rest, walls from rho0 (before)", {
        **_DYNAMIC, **_REST, "boundary.initial_pressure": "rest"}),
    ("dynamic", "density", {**_DYNAMIC, **_DENSITY}),
    ("dynamic", "density, delta-SPH 0.1", {**_DYNAMIC, **_DENSITY, "scheme.delta": 0.1}),
]
TANK_END = 3.0  # s
RHO, G, H = 1000.0, 9.81, 0.5


def tank_run(job: tuple[str, str, dict, str, float]) -> dict:
    """One 3 s tank (examples/hydrostatic_tank.toml, alpha = 0.1): the probe errors (time
    average over 2.5-3 s) and the particle noise at 3 s against both references."""
    boundary, masses, over, out, end = job
    from sphkit.reference.analytic import hydrostatic_pressure, hydrostatic_pressure_tait

    ds = sphkit.run(EX / "hydrostatic_tank.toml", output=out, progress=False,
                    overrides={"scheme.artificial_viscosity": 0.1, "run.end_time": end,
                               "run.output_interval": end / 10,
                               "run.probe_interval": 0.01, **over})
    c0 = float(ds.sound_speed.values[-1])
    f = ds.kind.values == "fluid"
    # the column's mass per width over rho0: H with rest masses, the sum of the Tait
    # densities of the hydrostatic start over rho0 with density masses (the run file's
    # ``mass`` / rho0 / width)
    depth = H
    if over["scheme.initial_mass"] == "density":
        dx = 0.02  # the example's
        rows = (np.arange(round(H / dx)) + 0.5) * dx
        B = RHO * c0**2 / 7.0
        depth = float(np.sum((RHO * G * (H - rows) / B + 1.0) ** (1 / 7.0)) * dx)
    y = ds.pressure_y.values
    late = ds.pressure.sel(probe_time=slice(end - 0.5, end)).mean("probe_time").values
    last = ds.isel(time=-1)
    yf, pf = last.y.values[f], last.p.values[f]
    scale = RHO * G * H
    inc, tait = hydrostatic_pressure(y, RHO, G, H), hydrostatic_pressure_tait(y, RHO, G, depth, c0)
    return {"boundary": boundary, "masses": masses, "y": y.tolist(),
            "probe_inc": ((late - inc) / scale).tolist(),
            "probe_tait": ((late - tait) / scale).tolist(),
            "noise_inc": float(np.sqrt(np.mean((pf - hydrostatic_pressure(yf, RHO, G, H))**2))
                               / scale),
            "noise_tait": float(np.sqrt(np.mean(
                (pf - hydrostatic_pressure_tait(yf, RHO, G, depth, c0))**2)) / scale),
            "speed": float(ds.max_speed[-1]), "t": ds.probe_time.values.tolist(),
            "bottom_tait": ((ds.pressure.values[:, 0] - tait[0]) / scale).tolist()}


def initial_imbalance(dx: float, over: dict) -> np.ndarray:
    """Net vertical acceleration / g (gravity included) of the fluid rows at t = 0 (bottom to
    top, averaged over the middle 60 % of the width): what the discrete pressure gradient of
    the hydrostatic start misses."""
    from sphkit.engine.assembly import assemble

    cfg = sphkit.load_config(EX / "hydrostatic_tank.toml", overrides={
        "scene.dx": dx, "run.progress": False, "scheme.artificial_viscosity": 0.1, **over})
    sim = assemble(cfg)
    sim.scheme.initialise()
    ps = sim.particles
    fl = ps.kind == 0
    x, y, ay = ps.pos[fl, 0], ps.pos[fl, 1], ps.acc[fl, 1] / G
    rows = np.round(y / dx - 0.5).astype(int)
    mid = np.abs(x - 0.5) < 0.3
    return np.array([ay[(rows == r) & mid].mean() for r in range(rows.max() + 1)])


def tanks(tmp: Path) -> list[str]:
    from concurrent.futures import ProcessPoolExecutor

    k = sphkit.load_config(EX / "hydrostatic_tank.toml").kernel
    kernel = f"{k.name.replace('_', ' ')} h = {k.h_over_dx:g} dx"
    c0 = 10 * math.sqrt(2 * G * H)
    jobs = [(b, m, o, str(tmp / f"tank{i}.nc"), TANK_END)
            for i, (b, m, o) in enumerate(TANK_RUNS)]
    # spawned workers: numba's threads do not survive a fork
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        res = list(pool.map(tank_run, jobs))
    lines = ["## Hydrostatic tank (examples/hydrostatic_tank.toml)", "",
             f"Water 0.5 m deep, 1 m wide, dx = 0.02 m, {kernel}, alpha = 0.1, c0 = 10 "
             f"sqrt(2 g H) = {c0:.1f} m/s, 3 s. Pressure at five depths on the centreline "
             "(Shepard kernel average of fluid particles, time average over 2.5-3 s, probes "
             "every 0.01 s) and particle noise = rms of p - p_ref over all fluid particles at "
             "3 s, both relative to rho g H, against two references: rho g (H - y) "
             "(incompressible) and the compressed Tait column of the same mass "
             "(`sphkit.reference.analytic.hydrostatic_pressure_tait`: the weight above each "
             "point, p(0) = g x mass per width; it lies below rho g (H - y) by up to 0.25 % "
             "of rho g H at this c0, and is the reference a weakly-compressible run must "
             "meet). Targets (issue 13): probe error <= 0.005, noise <= 0.02 against the Tait "
             "column. masses: `scheme.initial_mass`; dynamic walls start at "
             "`boundary.initial_pressure` = extrapolated unless said.", "",
             "| boundary | masses | max probe error, Tait column | max probe error, rho g "
             "(H - y) | noise, Tait column | noise, rho g (H - y) | max speed at 3 s (m/s) |",
             "|---|---|---|---|---|---|---|"]
    for r in res:
        lines.append(f"| {r['boundary']} | {r['masses']} | "
                     f"{np.abs(r['probe_tait']).max():.4f} | {np.abs(r['probe_inc']).max():.4f} "
                     f"| {r['noise_tait']:.4f} | {r['noise_inc']:.4f} | {r['speed']:.4f} |")
    (OUT / "tank.json").write_text(json.dumps(res))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for r in res:
        ax1.plot(r["probe_tait"], r["y"], "o-", label=f"{r['boundary']}, {r['masses']}")
        ax2.plot(r["t"], r["bottom_tait"], lw=0.7, label=f"{r['boundary']}, {r['masses']}")
    ax1.axvspan(-0.005, 0.005, color="0.9")
    ax1.set(xlabel="probe error vs Tait column / (rho g H), 2.5-3 s", ylabel="y (m)")
    ax1.legend(fontsize="x-small")
    ax2.set(xlabel="t (s)", ylabel="bottom probe (y = 0.05 m) error / (rho g H)",
            ylim=(-0.03, 0.03))
    fig.tight_layout()
    fig.savefig(OUT / "wcsph_tank.png", dpi=110)
    plt.close(fig)
    lines += ["", "![tank](wcsph_tank.png)", "",
              "### Where the error of the rest masses comes from", "",
              "The net vertical acceleration of the fluid rows at t = 0 over g (gravity "
              "included; zero for a start in discrete equilibrium), averaged over the middle "
              "60 % of the width: bottom row, middle row, third row from the top (the two "
              "surface rows are off balance at any dx, +7 % and -8 % of g). dummy_particles "
              "walls; the dynamic walls give the same figures with `initial_pressure = "
              "'extrapolated'`.", "",
              "| dx (m) | masses | bottom row | middle row | third row from the top |",
              "|---|---|---|---|---|"]
    for dx in (0.02, 0.01, 0.005):
        for masses in ("rest", "density"):
            a = initial_imbalance(dx, {"scheme.initial_mass": masses})
            lines.append(f"| {dx} | {masses} | {a[0]:.4f} | {a[len(a) // 2]:.4f} | "
                         f"{a[-3]:.4f} |")
    a = initial_imbalance(0.02, {"scheme.initial_mass": "rest", "boundary.name": "dynamic",
                                 "boundary.initial_pressure": "rest"})
    lines += ["", f"Dynamic walls starting at rho0 (`initial_pressure = 'rest'`): bottom row "
              f"{a[0]:.2f} g at dx = 0.02 m.", "", TANK_DIAGNOSIS, ""]
    return lines


TANK_DIAGNOSIS = (
    "With rest masses (m = rho0 dx^2) and densities from the hydrostatic start through the "
    "Tait equation, the particle volumes m / rho are smaller than the lattice cells the "
    "particles sit in, by p / (rho0 c0^2) (0.5 % at the bottom): the summation density is "
    "rho0 while the carried density is rho, and the symmetric pressure gradient sum_b m_b "
    "(p_a / rho_a^2 + p_b / rho_b^2) grad W then misses grad p / rho by about 3 p / (rho0 "
    "c0^2) (1.5 % at the bottom) plus the kernel's first moment on the lattice (0.26 % for "
    "Wendland C2 at h = 1.5 dx: sum_b V_b x_ab dW/dx = 0.9974). The column settles to a "
    "pressure gradient steeper by that much, about 1.2 % of rho g H at the bottom probe. "
    "The miss does not shrink with dx (the table above: the same at 0.02, 0.01 and 0.005 m); "
    "it scales with g H / c0^2. Masses from the initial density (`scheme.initial_mass = "
    "'density'`, fluid and walls) remove it, leaving the kernel moment and the settling of "
    "the Tait column (p / (rho0 c0^2), physical: the start is rho g (H - y), not the "
    "compressed column). The surface rows are not in balance at any dx (truncated kernel); "
    "the probes are 2.5 dx or more below the surface and 2.5 dx above the bottom, so the "
    "probe kernels reach no wall and no missing neighbour on the lattice. Dynamic walls "
    "that start at rho0 let the bottom rows fall into the wall at about 10 g; the wall "
    "rows overshoot into tension and the fluid keeps an odd-even pattern of rows (+-12 % "
    "of rho g H at the bottom at 3 s), the 4.9 % noise of the rest start.")


def taylor_green(tmp: Path, dxs: list[float]) -> list[str]:
    exact = -16 * math.pi**2 / 100
    lines = ["## Taylor-Green vortex (examples/taylor_green.toml)", "",
             "Re = 100, periodic unit square, wendland_c2 h = 1.5 dx, c0 = 10 U, Lind et al. "
             "(2012) shifting with A = 10, no background pressure. Decay rate = least-squares "
             f"slope of log(mean kinetic energy) over t in [0, 1]; exact {exact:.4f} 1/s.", "",
             "| dx | particles | rate (1/s) | rate / exact | KE(1) / exact |",
             "|---|---|---|---|---|"]
    fig, ax = plt.subplots(figsize=(6, 4))
    t_exact = np.linspace(0, 1, 50)
    ax.semilogy(t_exact, 0.25 * np.exp(exact * t_exact), "k-", label="exact")
    for dx in dxs:
        ds = sphkit.run(EX / "taylor_green.toml", output=tmp / f"tg{dx}.nc", progress=False,
                        overrides={"scene.dx": dx})
        t, ke = ds.probe_time.values, ds.kinetic_energy.values
        rate = np.polyfit(t, np.log(ke), 1)[0]
        lines.append(f"| {dx} | {ds.sizes['particle']} | {rate:.4f} | {rate / exact:.4f} | "
                     f"{ke[-1] / (0.25 * math.exp(exact * t[-1])):.4f} |")
        ax.semilogy(t, ke, "--", label=f"sphkit dx = {dx}")
    ax.set(xlabel="t (s)", ylabel="mean kinetic energy (m2/s2)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / "wcsph_taylor_green.png", dpi=110)
    return lines + ["", "![Taylor-Green](wcsph_taylor_green.png)", "",
                    "Without shifting the particles clump along the stagnation lines after "
                    "t ~ 0.15 s and the fitted rate is about 4x the exact one (measured with "
                    "`--set scheme.shifting=0.0`)."]


def splice(page: Path, section: list[str]) -> str:
    """The page with its section of the same '## ' heading replaced by ``section``."""
    old = page.read_text().split("\n")
    head = section[0]
    i = old.index(head)
    j = next((k for k in range(i + 1, len(old)) if old[k].startswith("## ")), len(old))
    return "\n".join(old[:i] + section + old[j:])


def main() -> None:
    global TANK_END
    quick = "--quick" in sys.argv
    for arg in sys.argv[1:]:
        if arg.startswith("--tank-end="):  # a short smoke run of the tank section
            TANK_END = float(arg.split("=", 1)[1])
    OUT.mkdir(parents=True, exist_ok=True)
    if "--only-tank" in sys.argv:  # regenerate the tank section alone
        with tempfile.TemporaryDirectory() as tmp:
            section = tanks(Path(tmp))
        (OUT / "wcsph.md").write_text(splice(OUT / "wcsph.md", section))
        print(f"wrote the tank section of {OUT / 'wcsph.md'}")
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        lines = ["# WCSPH validation", "",
                 "Generated by `python docs/scripts/wcsph_validation.py` (numbers are what that "
                 "run measured; wall times on the 2-core CI machine class).", ""]
        lines += dam_breaks(tmp, [24, 48] if quick else [24, 48, 96])
        lines += tanks(tmp)
        lines += taylor_green(tmp, [0.04, 0.02] if quick else [0.04, 0.02, 0.01])
    (OUT / "wcsph.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT / 'wcsph.md'}")


if __name__ == "__main__":
    main()

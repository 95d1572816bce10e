"""Regenerate docs/validation/wcsph.md and its figures: the WCSPH dam break against
Koshizuka & Oka (1996) and Martin & Moyce (1952) at three resolutions, the hydrostatic tank
with each boundary plugin, and the Taylor-Green decay rate at three resolutions.

    python docs/scripts/wcsph_validation.py [--quick]

Takes about 10 minutes on 2 cores (the L/96 dam break dominates); --quick skips L/96 and
dx = 0.01.
"""

from __future__ import annotations

import math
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
              "0.1 scales with h).", ""]
    return lines


def tanks(tmp: Path) -> list[str]:
    k = sphkit.load_config(EX / "hydrostatic_tank.toml").kernel
    kernel = f"{k.name.replace('_', ' ')} h = {k.h_over_dx:g} dx"
    lines = ["## Hydrostatic tank (examples/hydrostatic_tank.toml)", "",
             f"Water 0.5 m deep, 1 m wide, dx = 0.02 m, {kernel}, alpha = 0.1, "
             "3 s. Pressure at five depths on the centreline (kernel average of fluid particles, "
             "time average over 2.5-3 s) against rho g (H - y), relative to rho g H; particle "
             "noise = rms of p - rho g (H - y) over all fluid particles at 3 s.", "",
             "| boundary | max probe error / rho g H | particle noise / rho g H "
             "| max speed at 3 s (m/s) |",
             "|---|---|---|---|"]
    for boundary in ("dummy_particles", "dynamic"):
        ds = sphkit.run(EX / "hydrostatic_tank.toml", output=tmp / f"tank_{boundary}.nc",
                        progress=False,
                        overrides={"boundary.name": boundary, "scheme.artificial_viscosity": 0.1,
                                   "run.end_time": 3.0, "run.probe_interval": 0.05})
        scale = 1000 * 9.81 * 0.5
        late = ds.pressure.sel(probe_time=slice(2.5, 3.0)).mean("probe_time").values
        err = np.abs(late - 1000 * 9.81 * (0.5 - ds.pressure_y.values)).max() / scale
        last = ds.isel(time=-1)
        f = ds.kind.values == "fluid"
        dev = last.p.values[f] - 1000 * 9.81 * (0.5 - last.y.values[f])
        noise = np.sqrt(np.mean(dev**2))
        lines.append(f"| {boundary} | {err:.4f} | {noise / scale:.4f} | "
                     f"{float(ds.max_speed[-1]):.4f} |")
    return lines + [""]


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


def main() -> None:
    quick = "--quick" in sys.argv
    OUT.mkdir(parents=True, exist_ok=True)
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

"""Lid-driven cavity against Ghia, Ghia & Shin (1982): docs/validation/lid_driven_cavity.md.

Every case is examples/lid_driven_cavity.toml (Re 100) or examples/lid_driven_cavity_re1000.toml
(Re 1000): a unit square of a rho = 1 kg/m^3 fluid, the lid sliding in place at U = 1 m/s,
WCSPH (c0 = 10 U, particle shifting A = 2), Wendland C2 with h = 1.5 dx, Adami no-slip walls,
at the resolutions of ``CASES``, with only ``scene.dx``, ``run.end_time`` and the output
intervals changed; Re 100 also with isph_three_step (its defaults, alpha = 0.05). The
centreline probes (Shepard kernel averages at Ghia's interior stations) are averaged over
the last third of the run (after the spin-up; the page reports how much the kinetic energy
still varies there) and compared with Ghia's tables by the RMS and the largest deviation over
the stations, in units of U.

Usage (from the repository root)::

    python docs/scripts/lid_driven_cavity.py                    # every case
    python docs/scripts/lid_driven_cavity.py --case re100-wcsph  # some (the page keeps the
                                                                # others' last results)
    python docs/scripts/lid_driven_cavity.py --page-only         # page and figure from JSON

Every case took 1949 s (33 min) in all on one numba thread of a shared, loaded 2-core
machine, the L/50 Re 100 case 540 s of it. It writes docs/validation/lid_driven_cavity.json
(every number),
docs/validation/lid_driven_cavity.png and rewrites the page. Each case runs in this process
with the numba threads the environment gives (NUMBA_NUM_THREADS).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "validation"
EXAMPLES = {100: ROOT / "examples" / "lid_driven_cavity.toml",
            1000: ROOT / "examples" / "lid_driven_cavity_re1000.toml"}
#: scheme tables (replacing the example's [scheme]) by name
SCHEMES = {"wcsph": None,
           # the default alpha = 0.25 blows up within 15 steps in this closed cavity
           "isph_three_step": {"name": "isph_three_step", "alpha": 0.05}}
#: case -> (Reynolds number, scheme, cells across the cavity L / dx, simulated time L / U):
#: Re 100 is steady after ~5 L/U, Re 1000 needs longer (its vortex spins up more slowly)
CASES = {"re100-wcsph": (100, "wcsph", (25, 36, 50), 12.0),
         "re1000-wcsph": (1000, "wcsph", (25, 36), 20.0),
         # 11,236 particles and 8e4 steps: about 10 minutes on 2 idle cores
         "re1000-wcsph-L100": (1000, "wcsph", (100,), 30.0),
         "re100-isph_three_step": (100, "isph_three_step", (25, 36), 12.0)}
PROBE_INTERVAL = 0.25  # L / U
AVERAGE = 1.0 / 3.0  # share of the run, at its end, that the profiles are averaged over


def run_case(re: int, scheme: str, cells: int, end: float) -> dict:
    """One run: time-averaged centreline profiles, their deviation from Ghia, timings."""
    import sphkit
    from sphkit.api.errors import InstabilityError
    from sphkit_plugins.scenes.lid_driven_cavity import ghia_profiles

    over = {"scene.dx": 1.0 / cells, "run.end_time": end, "run.output_interval": end,
            "run.probe_interval": PROBE_INTERVAL, "run.progress": False}
    if SCHEMES[scheme] is not None:
        over["scheme"] = SCHEMES[scheme]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            ds = sphkit.run(EXAMPLES[re], overrides=over, output=Path(tmp) / "cavity.nc")
        except InstabilityError as err:  # recorded on the page, not hidden
            return {"re": re, "scheme": scheme, "cells": cells, "dx": 1.0 / cells,
                    "end_time": end, "status": str(err).split(":")[0], "failed": True,
                    "wall_time_s": round(time.perf_counter() - t0, 1)}
        ds.load()
    wall = time.perf_counter() - t0
    t = ds.probe_time.values
    late = t >= (1.0 - AVERAGE) * end - 1e-9
    u = ds.u_centreline.values[late].mean(axis=0)
    v = ds.v_centreline.values[late].mean(axis=0)
    y = ds.u_centreline_y.values
    x = ds.v_centreline_x.values
    g = ghia_profiles(re)
    du = u - np.interp(y, g["y"], g["u"])
    dv = v - np.interp(x, g["x"], g["v"])
    ke = ds.kinetic_energy.values
    return {
        "re": re, "scheme": scheme, "cells": cells, "dx": 1.0 / cells, "end_time": end,
        "status": ds.attrs["status"], "steps": int(ds.attrs["steps"]),
        "particles": int(ds.sizes["particle"]), "wall_time_s": round(wall, 1),
        "y": y.tolist(), "u": u.tolist(), "x": x.tolist(), "v": v.tolist(),
        "u_rms": float(np.sqrt(np.mean(du**2))), "u_max": float(np.abs(du).max()),
        "v_rms": float(np.sqrt(np.mean(dv**2))), "v_max": float(np.abs(dv).max()),
        "u_min": float(u.min()), "v_min": float(v.min()), "v_max_value": float(v.max()),
        # unsteadiness over the averaging window: spread of the kinetic energy / its mean
        "ke_spread": float(np.ptp(ke[late]) / np.mean(ke[late])),
        "probe_time": t.tolist(), "kinetic_energy": ke.tolist(),
    }


def observed_order(rows: list[dict], key: str) -> float:
    """Least-squares slope of log(error) against log(dx) over the resolutions."""
    dx = np.log([r["dx"] for r in rows])
    e = np.log([r[key] for r in rows])
    return float(np.polyfit(dx, e, 1)[0]) if len(rows) > 1 else math.nan


def plot(results: dict[str, list[dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sphkit_plugins.scenes.lid_driven_cavity import ghia_profiles

    res = [k for k in CASES if k in results]
    fig, axes = plt.subplots(len(res), 3, figsize=(13, 4.2 * len(res)), squeeze=False)
    for row, key in zip(axes, res, strict=True):
        re, scheme = CASES[key][:2]
        g = ghia_profiles(re)
        title = f"Re = {re}, {scheme}"
        for r in results[key]:
            if r.get("failed"):
                continue
            lab = f"L/dx = {r['cells']}"
            row[0].plot(r["u"], r["y"], "-o", ms=3, label=lab)
            row[1].plot(r["x"], r["v"], "-o", ms=3, label=lab)
            row[2].plot(r["probe_time"], r["kinetic_energy"], label=lab)
        row[0].plot(g["u"], g["y"], "ks", mfc="none", label="Ghia et al. (1982)")
        row[1].plot(g["x"], g["v"], "ks", mfc="none", label="Ghia et al. (1982)")
        row[0].set(xlabel="u / U at x = L/2", ylabel="y / L", title=title)
        row[1].set(xlabel="x / L", ylabel="v / U at y = L/2", title=title)
        row[2].set(xlabel="t U / L", ylabel="kinetic energy (J/m)", title=title)
        end = CASES[key][3]
        row[2].axvspan((1 - AVERAGE) * end, end, color="0.9", label="averaged")
        for ax in row:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(data: dict) -> str:
    results = data["results"]
    lines = [
        "# Lid-driven cavity (Ghia, Ghia & Shin 1982)",
        "",
        "Generated by `docs/scripts/lid_driven_cavity.py`; do not edit by hand. "
        f"Last run {data['date']} on {data['machine']}, {data['threads']} numba thread(s), "
        f"{sum(r['wall_time_s'] for rows in results.values() for r in rows):.0f} s for all "
        "cases (on a shared, loaded machine: the times are for orientation, not benchmarks).",
        "",
        "A unit square of fluid (rho = 1 kg/m^3) at rest, walls on all four sides; the top "
        "wall slides at U = 1 m/s along x while its particles stay in place: the "
        "`lid_driven_cavity` scene gives the lid block a `wall_velocity` of (U, 0), the "
        "dummy-particle boundary imposes it (v_w = 2 U - the fluid's kernel average) and the "
        "scheme never moves the lid, whose `vel` is 0. The material's viscosity sets "
        "Re = rho U L / mu (mu = 0.01 Pa s: Re 100; 0.001: Re 1000). The configs are "
        "`examples/lid_driven_cavity.toml` and `examples/lid_driven_cavity_re1000.toml` "
        "(WCSPH, c0 = 10 U, particle shifting A = 2, Wendland C2 with h = 1.5 dx), run at "
        "each L/dx with only `scene.dx`, `run.end_time` and the output intervals changed.",
        "",
        "The probes `u_centreline` (u at x = L/2) and `v_centreline` (v at y = L/2) are "
        "Shepard kernel averages of the fluid at Ghia's interior stations (15 and 15), "
        f"averaged over the last {AVERAGE:.0%} of each run; errors are the RMS and the "
        "largest deviation from Ghia's tables over those stations, in units of U. "
        "`KE spread` is the range of the kinetic energy over the averaging window over its "
        "mean: how far from steady the window is.",
        "",
        "![centreline profiles and kinetic energy](lid_driven_cavity.png)",
        "",
    ]
    for key in [k for k in CASES if k in results]:
        rows = results[key]
        re, scheme = CASES[key][:2]
        end = CASES[key][3]
        lines += [f"## Re = {re}, {scheme}, to t = {end:g} L/U", "",
                  "| L/dx | particles | t end (L/U) | steps | wall time (s) | u RMS | u max | "
                  "v RMS | v max | min u (Ghia) | KE spread |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        ghia_min = {100: -0.21090, 1000: -0.38289}.get(re, math.nan)
        for r in rows:
            if r.get("failed"):
                lines.append(f"| {r['cells']} | | {r['end_time']:g} | | "
                             f"{r['wall_time_s']:.0f} | {r['status']} | | | | | |")
                continue
            lines.append(
                f"| {r['cells']} | {r['particles']} | {r['end_time']:g} | {r['steps']} | "
                f"{r['wall_time_s']:.0f} | {r['u_rms']:.4f} | {r['u_max']:.4f} | "
                f"{r['v_rms']:.4f} | {r['v_max']:.4f} | {r['u_min']:.3f} ({ghia_min:.3f}) | "
                f"{r['ke_spread']:.3f} |")
        rows = [r for r in rows if not r.get("failed")]
        if len(rows) > 1:
            lines += ["", "Observed order (least-squares slope of log error against log dx): "
                      + ", ".join(f"{k.replace('_', ' ')} {observed_order(rows, k):.2f}"
                                  for k in ("u_rms", "u_max", "v_rms", "v_max")) + "."]
        lines.append("")
    lines += ["## Reading the numbers", "", data.get("notes", "").strip(), ""]
    return "\n".join(lines)


NOTES = """
Re 100, wcsph: the RMS error of u falls from 0.068 to 0.030 between L/25 and L/50 (observed
order about 1.2) and its largest deviation from 0.15 to 0.05; v improves more slowly (order
about 0.5). The largest deviations sit at the stations next to the lid (y = 0.95-0.98 L,
within a kernel support of it, where the Shepard average sees fluid on one side only) and
shrink with the support. The minimum of u (the primary vortex's return flow) settles at
-0.18 against Ghia's -0.211: a 15 % deficit that refinement from L/36 to L/50 does not
reduce, so the remaining error is not only resolution (the weak compressibility at
c0 = 10 U, the shifting and the Shepard average are the candidates; not separated here).

Re 1000, wcsph, L/25 and L/36 to t = 20 L/U: no valid result. The kinetic energy stays
near 0.01 J/m until t = 11 L/U (L/36) or 14 L/U (L/25), then jumps to about 0.04 and swings
by tens of percent: the runs do not settle (KE spread 0.5 and 1.3 over the window), and an
earlier run of this script to t = 30 L/U blew up at t = 27.9 L/U at L/25 (a particle above
the speed bound 10 U), hence the end time of 20. The profiles averaged over that window are
far from Ghia's (RMS 0.2 of U, barely changing with refinement): the layers under the lid
and along the right wall are a few particles thick at these resolutions.

Re 1000, wcsph, L/100 to t = 30 L/U (11,236 particles, 87,470 steps, 836 s on two idle
cores): it completes and the window is steadier (KE spread 0.11), but the profiles are still
far from Ghia's: u RMS 0.149 and v RMS 0.192 of U, and the primary vortex is weak (min u
-0.18 against -0.383). Its last frame passes the density-error bound (6.6 % against 5 %).
The energy flag the run also reported is the health check's, not the flow's: the budget did
not count the lid's work; it now skips the energy check for walls with a wall_velocity.
Whether the error comes from too short a spin-up at Re 1000 or from the scheme
(weak compressibility at c0 = 10 U, Lind shifting) is not separated here.

Re 100, isph_three_step: with its default alpha = 0.25 the closed cavity blows up within 15
steps (with wall_pressure = "ppe" and alpha = 0.1 it ran but blew up at t = 8.6 L/U at L/25);
with alpha = 0.05 it completes at L/25 and L/36, with two to four times the wcsph error, a
weaker vortex (min u -0.13 and -0.155, lower kinetic energy) and no convergence at these
resolutions: the u error falls little (RMS 0.124 to 0.112) and the v error grows (0.070 to
0.087). The scheme has no particle shifting; without it the particles of this closed,
shearing flow cluster, which is the likely cause (not verified here).
"""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", nargs="+", default=list(CASES), choices=list(CASES),
                    help="cases to run")
    ap.add_argument("--page-only", action="store_true",
                    help="run nothing: redraw the figure and the page from the JSON")
    args = ap.parse_args(argv)
    path = OUT / "lid_driven_cavity.json"
    if args.page_only:
        data = json.loads(path.read_text())
        data["notes"] = NOTES
        path.write_text(json.dumps(data, indent=1) + "\n")
        plot(data["results"], OUT / "lid_driven_cavity.png")
        (OUT / "lid_driven_cavity.md").write_text(render(data))
        return
    old = json.loads(path.read_text())["results"] if path.exists() else {}
    # results of runs before the scheme was part of a case's name were wcsph runs
    old = {(k if "-" in k else f"re{k}-wcsph"): v for k, v in old.items()}
    t0 = time.perf_counter()
    results = {k: v for k, v in old.items() if k in CASES and k not in args.case}
    for key in args.case:
        re, scheme, cells_list, end = CASES[key]
        rows = []
        for cells in cells_list:
            r = run_case(re, scheme, cells, end)
            errors = "" if r.get("failed") else (
                f"u rms {r['u_rms']:.4f} max {r['u_max']:.4f}, v rms {r['v_rms']:.4f} max "
                f"{r['v_max']:.4f}, ")
            print(f"{key} L/dx {cells}: {errors}{r['wall_time_s']:.0f} s, {r['status']}",
                  flush=True)
            rows.append(r)
        results[key] = rows
    data = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "machine": f"{platform.machine()} {os.cpu_count()} cpu",
            "threads": os.environ.get("NUMBA_NUM_THREADS", "default"),
            "wall_time_s": time.perf_counter() - t0, "results": results, "notes": NOTES}
    path.write_text(json.dumps(data, indent=1) + "\n")
    plot(results, OUT / "lid_driven_cavity.png")
    (OUT / "lid_driven_cavity.md").write_text(render(data))


if __name__ == "__main__":
    main()

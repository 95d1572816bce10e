"""Lid-driven cavity against Ghia, Ghia & Shin (1982): docs/validation/lid_driven_cavity.md.

Every case is examples/lid_driven_cavity.toml (Re 100) or examples/lid_driven_cavity_re1000.toml
(Re 1000): a unit square of a rho = 1 kg/m^3 fluid, the lid sliding in place at U = 1 m/s,
WCSPH (c0 = 10 U, particle shifting A = 2), Wendland C2 with h = 1.5 dx, Adami no-slip walls,
at the resolutions of ``RESOLUTIONS``, with only ``scene.dx``, ``run.end_time`` and the output
intervals changed. The centreline probes (Shepard kernel averages at Ghia's interior
stations) are averaged over the last third of the run (steady state: the kinetic energy
changes by less than its frame-to-frame noise there) and compared with Ghia's tables by the
RMS and the largest deviation over the stations, in units of U.

Usage (from the repository root)::

    python docs/scripts/lid_driven_cavity.py            # Re 100 and Re 1000
    python docs/scripts/lid_driven_cavity.py --re 100   # Re 100 only (the page keeps the
                                                        # Re 1000 results of the last full run)

It writes docs/validation/lid_driven_cavity.json (every number),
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
#: cells across the cavity (L / dx) of each Reynolds number
RESOLUTIONS = {100: (25, 36, 50), 1000: (25, 36)}
#: simulated time (L / U) of each Reynolds number: Re 100 is steady after ~5 L/U, Re 1000
#: needs longer (its primary vortex spins up on the viscous time scale)
END_TIME = {100: 12.0, 1000: 30.0}
PROBE_INTERVAL = 0.25  # L / U
AVERAGE = 1.0 / 3.0  # share of the run, at its end, that the profiles are averaged over


def run_case(re: int, cells: int) -> dict:
    """One run: time-averaged centreline profiles, their deviation from Ghia, timings."""
    import sphkit
    from sphkit_plugins.scenes.lid_driven_cavity import ghia_profiles

    end = END_TIME[re]
    over = {"scene.dx": 1.0 / cells, "run.end_time": end, "run.output_interval": end,
            "run.probe_interval": PROBE_INTERVAL, "run.progress": False}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        ds = sphkit.run(EXAMPLES[re], overrides=over, output=Path(tmp) / "cavity.nc")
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
        "re": re, "cells": cells, "dx": 1.0 / cells, "end_time": end,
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

    res = sorted(results, key=int)
    fig, axes = plt.subplots(len(res), 3, figsize=(13, 4.2 * len(res)), squeeze=False)
    for row, key in zip(axes, res, strict=True):
        re = int(key)
        g = ghia_profiles(re)
        for r in results[key]:
            lab = f"L/dx = {r['cells']}"
            row[0].plot(r["u"], r["y"], "-o", ms=3, label=lab)
            row[1].plot(r["x"], r["v"], "-o", ms=3, label=lab)
            row[2].plot(r["probe_time"], r["kinetic_energy"], label=lab)
        row[0].plot(g["u"], g["y"], "ks", mfc="none", label="Ghia et al. (1982)")
        row[1].plot(g["x"], g["v"], "ks", mfc="none", label="Ghia et al. (1982)")
        row[0].set(xlabel="u / U at x = L/2", ylabel="y / L", title=f"Re = {re}")
        row[1].set(xlabel="x / L", ylabel="v / U at y = L/2", title=f"Re = {re}")
        row[2].set(xlabel="t U / L", ylabel="kinetic energy (J/m)", title=f"Re = {re}")
        end = results[key][0]["end_time"]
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
    for key in sorted(results, key=int):
        rows = results[key]
        re = int(key)
        lines += [f"## Re = {re}", "",
                  "| L/dx | particles | t end (L/U) | steps | wall time (s) | u RMS | u max | "
                  "v RMS | v max | min u (Ghia) | KE spread |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        ghia_min = {100: -0.21090, 1000: -0.38289}.get(re, math.nan)
        for r in rows:
            lines.append(
                f"| {r['cells']} | {r['particles']} | {r['end_time']:g} | {r['steps']} | "
                f"{r['wall_time_s']:.0f} | {r['u_rms']:.4f} | {r['u_max']:.4f} | "
                f"{r['v_rms']:.4f} | {r['v_max']:.4f} | {r['u_min']:.3f} ({ghia_min:.3f}) | "
                f"{r['ke_spread']:.3f} |")
        if len(rows) > 1:
            lines += ["", "Observed order (least-squares slope of log error against log dx): "
                      + ", ".join(f"{k.replace('_', ' ')} {observed_order(rows, k):.2f}"
                                  for k in ("u_rms", "u_max", "v_rms", "v_max")) + "."]
        lines.append("")
    lines += ["## Reading the numbers", "", data.get("notes", "").strip(), ""]
    return "\n".join(lines)


NOTES = """
Re 100: the error shrinks with refinement at the observed orders above, below first order:
the WCSPH profile carries particle noise (a probe averages about 7 particles, and the
average over the window removes only part of it) and the stations next to the lid
(y = 0.95-0.98 L, within one kernel support of it) see the fluid on one side only, so the
largest deviation sits there at every resolution. Re 1000 at these resolutions is
under-resolved: the wall layers under the lid are 2-3 particles thick, so the primary
vortex is weaker than Ghia's (min u above -0.38) and the secondary vortices are not
resolved; the table reports what the runs give, not a convergence claim.

isph_three_step does not complete this case: with its default extrapolated wall rows the
closed cavity blows up within 15 steps, and with `wall_pressure = "ppe"` and `alpha = 0.1`
it runs but blows up at t = 8.6 L/U at L/dx = 25 (particles cluster without a shifting
term, which the scheme does not have). tests/test_lid_driven_cavity.py checks that its lid
stays in place and drags the fluid over the first 0.5 L/U.
"""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--re", type=int, nargs="+", default=sorted(RESOLUTIONS),
                    choices=sorted(RESOLUTIONS), help="Reynolds numbers to run")
    args = ap.parse_args(argv)
    path = OUT / "lid_driven_cavity.json"
    old = json.loads(path.read_text())["results"] if path.exists() else {}
    t0 = time.perf_counter()
    results = {k: v for k, v in old.items() if int(k) not in args.re}
    for re in args.re:
        rows = []
        for cells in RESOLUTIONS[re]:
            r = run_case(re, cells)
            print(f"Re {re} L/dx {cells}: u rms {r['u_rms']:.4f} max {r['u_max']:.4f}, "
                  f"v rms {r['v_rms']:.4f} max {r['v_max']:.4f}, {r['wall_time_s']:.0f} s",
                  flush=True)
            rows.append(r)
        results[str(re)] = rows
    data = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "machine": f"{platform.machine()} {os.cpu_count()} cpu",
            "threads": os.environ.get("NUMBA_NUM_THREADS", "default"),
            "wall_time_s": time.perf_counter() - t0, "results": results, "notes": NOTES}
    path.write_text(json.dumps(data, indent=1) + "\n")
    plot(results, OUT / "lid_driven_cavity.png")
    (OUT / "lid_driven_cavity.md").write_text(render(data))


if __name__ == "__main__":
    main()

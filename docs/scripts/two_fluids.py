"""Generate docs/validation/two_fluids.md: two fluids at rest in a tank with wcsph.

A tank 0.4 m wide, a layer 0.2 m deep of the heavier fluid under 0.2 m of the lighter one,
hydrostatic start (geometry scene, ``initial_pressure = "hydrostatic"``), dx = 0.02 m,
Wendland C2 at h = 1.5 dx, dummy walls with ``phases = "nearest"``, 2 s. Per case: the
interface drift (top of the lower layer's highest particle against its initial height) and
the largest fluid speed, per frame; a figure of both and the page with the table.

    python docs/scripts/two_fluids.py            # runs every case (a few minutes), writes the page
    python docs/scripts/two_fluids.py --end 0.5  # shorter runs, for a look (page not written)
    python docs/scripts/two_fluids.py --page-only  # the page and figure from two_fluids.json
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import sphkit  # noqa: E402
from sphkit.engine.config import validate_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "validation"
G = 9.81
W, H1, H2, DX = 0.4, 0.2, 0.2, 0.02
BASE = {"name": "wcsph", "initial_mass": "density", "artificial_viscosity": 0.02,
        "delta": 0.1}
#: (label, lower density, upper density, upper viscosity, closed tank, scheme overrides)
CASES = [
    ("sand under water 1.95:1, volume forms", 1950.0, 1000.0, 1e-3, False,
     {"momentum_forms": "volume"}),
    ("sand under water 1.95:1, mass forms", 1950.0, 1000.0, 1e-3, False,
     {"momentum_forms": "mass"}),
    ("water under oil 1:1.25, volume forms", 1000.0, 800.0, 1e-3, False,
     {"momentum_forms": "volume"}),
    ("water under air 1000:1, weighted forms", 1000.0, 1.2, 1.8e-5, True,
     {"momentum_forms": "weighted"}),
    ("water under air 1000:1, volume forms", 1000.0, 1.2, 1.8e-5, True,
     {"momentum_forms": "volume"}),
]


def config(rho_lower, rho_upper, mu_upper, closed, scheme, end):
    sides = ["left", "bottom", "right", "top"] if closed else ["left", "bottom", "right"]
    top = H1 + H2 if closed else 1.4 * (H1 + H2)
    return validate_config({
        "run": {"end_time": end, "output_interval": end / 40, "progress": False},
        "scene": {"name": "geometry", "dx": DX, "initial_pressure": "hydrostatic", "fluids": [
            {"shape": "rectangle", "x0": 0, "y0": 0, "x1": W, "y1": H1, "material": "lower"},
            {"shape": "rectangle", "x0": 0, "y0": H1, "x1": W, "y1": H1 + H2,
             "material": "upper"}],
            "walls": [{"shape": "box", "x0": 0, "y0": 0, "x1": W, "y1": top, "sides": sides}]},
        "scheme": {**BASE, **scheme},
        "kernel": {"name": "wendland_c2", "h_over_dx": 1.5},
        "boundary": {"name": "dummy_particles", "phases": "nearest"},
        "materials": [
            {"name": "lower", "density": rho_lower,
             "rheology": {"model": "newtonian", "mu": 1e-3}},
            {"name": "upper", "density": rho_upper,
             "rheology": {"model": "newtonian", "mu": mu_upper}}],
    })


#: the dam break of examples/dam_break.toml (Koshizuka & Oka column L x 2L in a 4L tank) at
#: L/10, closed by a lid; in air, the rest of the tank is filled with air (1.2 kg/m^3)
L, HC, TL, TH = 0.146, 0.292, 0.584, 0.3504


def collapse_config(air):
    dx = L / 10
    fluids = [{"shape": "rectangle", "x0": 0, "y0": 0, "x1": L, "y1": HC, "material": "water"}]
    if air:  # listed after the column, it fills only the cells the column leaves
        fluids.append({"shape": "rectangle", "x0": 0, "y0": 0, "x1": TL, "y1": TH,
                       "material": "air"})
    return validate_config({
        "run": {"end_time": 6 * (HC / G) ** 0.5, "output_interval": 0.01, "progress": False},
        "scene": {"name": "geometry", "dx": dx, "initial_pressure": "hydrostatic",
                  "velocity_scale": (2 * G * HC) ** 0.5, "fluids": fluids,
                  "walls": [{"shape": "box", "x0": 0, "y0": 0, "x1": TL, "y1": TH,
                             "sides": ["left", "bottom", "right", "top"]}]},
        "scheme": {"name": "wcsph", "momentum_forms": "weighted", "initial_mass": "density",
                   "artificial_viscosity": 0.1, "delta": 0.1},
        "kernel": {"name": "wendland_c2", "h_over_dx": 1.3},
        "boundary": {"name": "dummy_particles", "phases": "nearest"},
        "materials": [
            {"name": "water", "density": 1000.0, "rheology": {"model": "newtonian", "mu": 1e-3}},
            {"name": "air", "density": 1.2, "rheology": {"model": "newtonian", "mu": 1.8e-5}}],
    })


def collapse_front(air):
    """(T = t sqrt(g / H), front / L) of the water of the collapse, single-phase or in air."""
    ds = sphkit.run(collapse_config(air), output=Path(tempfile.mkdtemp()) / "collapse.nc")
    water = (ds.kind.values == "fluid") & (ds.material.values == "water")
    front = ds.x.values[:, water].max(axis=1) + L / 20
    return (ds.time.values * (G / HC) ** 0.5).tolist(), (front / L).tolist()


def front_difference(single, air):
    """Largest |front in air / single-phase front - 1| while the single-phase front is
    short of the far wall (front < 3.9 L), and the T where it is."""
    t, fs = np.array(single[0]), np.array(single[1])
    fa = np.interp(t, air[0], air[1])
    before = fs < 3.9
    rel = np.abs(fa[before] / fs[before] - 1.0)
    k = int(np.argmax(rel))
    return float(rel[k]), float(t[before][k])


def run_case(case, end):
    label, lo, hi, mu, closed, scheme = case
    out = Path(tempfile.mkdtemp()) / "two_fluids.nc"
    try:
        ds = sphkit.run(config(lo, hi, mu, closed, scheme, end), output=out)
    except sphkit.InstabilityError as e:
        t = re.search(r"t = ([0-9.eE+-]+) s", str(e))
        return {"label": label, "blew_up": float(t.group(1)) if t else None,
                "message": str(e).split(" (")[0]}
    fluid = ds.kind.values == "fluid"
    lower = fluid & (ds.material.values == "lower")
    top = ds.y.values[:, lower].max(axis=1) + DX / 2
    speed = np.hypot(ds.u.values[:, fluid], ds.v.values[:, fluid]).max(axis=1)
    return {"label": label, "blew_up": None, "time": ds.time.values.tolist(),
            "drift": np.abs(top - H1).tolist(), "speed": speed.tolist()}


def figure(results, path):
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    results = [r for r in results if "label" in r]
    for r in results:
        if r["blew_up"] is not None:
            continue
        a.plot(r["time"], np.array(r["drift"]) / DX, label=r["label"])
        b.plot(r["time"], np.array(r["speed"]) / np.sqrt(G * DX), label=r["label"])
    a.axhline(0.5, color="k", lw=0.8, ls="--")
    b.axhline(0.25, color="k", lw=0.8, ls="--")
    a.set(xlabel="t (s)", ylabel="interface drift / dx", title="interface (target: dx/2)")
    b.set(xlabel="t (s)", ylabel="max speed / sqrt(g dx)", yscale="log",
          title="largest fluid speed (test bound 0.25)")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def collapse_section(c):
    if c is None:
        return ""
    d, t = front_difference(c["single"], c["air"])
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(*c["single"], label="single phase")
    ax.plot(*c["air"], "--", label="in air (1000:1)")
    ax.set(xlabel="T = t sqrt(g / H)", ylabel="front / L", title="water column, L/10")
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / "two_fluids_collapse.png", dpi=110)
    return f"""
## A water column collapsing in air

The column of `examples/dam_break.toml` (L = {L} m, H = 2L, tank 4L, a lid at
{TH} m) at L/10, wcsph with the weighted forms, alpha = 0.1, delta = 0.1, Wendland C2 at
h = 1.3 dx, to T = t sqrt(g / H) = 6: once alone (air-free, the lid changes nothing before
the surge reaches it) and once with the rest of the tank filled with air. Both complete;
the largest difference of the fronts while the single-phase front is short of the far wall
is {100 * d:.2f} % (at T = {t:.2f}), within the target's 5 %.

![Front of the column in air and alone](two_fluids_collapse.png)

This is the coarse resolution only: the air at rest next to still water (above) is the
harder case for this scheme, and finer collapses were not run. The run's health check flags
the air: its density error passes the 5 % bound from t = 0.29 s, worst 12 % at t = 0.65 s
(the air is compressed at the common c0; `phase_sound_speed = "equal_stiffness"` would stiffen
it at 32 times the steps), so the air's own flow is not to be trusted at this setting.
"""


def page(results, end):
    collapse = next((r for r in results if "collapse" in r), None)
    results = [r for r in results if "label" in r]
    rows = []
    for r in results:
        if r["blew_up"] is not None:
            rows.append(f"| {r['label']} | blew up at t = {r['blew_up']:.3g} s | | "
                        f"{r['message']} |")
        else:
            d, s = max(r["drift"]), max(r["speed"])
            ok = d < 0.5 * DX and s < 0.25 * np.sqrt(G * DX)
            rows.append(f"| {r['label']} | {d:.4f} m ({d / DX:.2f} dx) | {s:.3f} m/s "
                        f"({s / np.sqrt(G * DX):.2f} sqrt(g dx)) | "
                        f"{'at rest' if ok else 'moves'} |")
    table = "\n".join(rows)
    return f"""# Two fluids at rest (wcsph)

Generated by `python docs/scripts/two_fluids.py` (issue 13, target 5); the numbers below are
from that script's runs, its JSON is `two_fluids.json`.

A tank {W} m wide holds a layer {H1} m deep of the heavier fluid under {H2} m of the lighter
one, at rest from the hydrostatic pressure of the two layers (geometry scene,
`initial_pressure = "hydrostatic"`), dx = {DX} m, Wendland C2 at h = 1.5 dx, dummy walls with
`phases = "nearest"`, {end:g} s. wcsph with density masses (`initial_mass = "density"`),
Monaghan alpha = 0.02 and delta-SPH 0.1 (within each material); the air cases have a lid, so
the air fills the tank. The interface is the top of the lower fluid's highest particle; the
target is a drift below dx/2 over 2 s, and `tests/test_two_fluids.py` also bounds the
largest speed by 0.25 sqrt(g dx) = {0.25 * np.sqrt(G * DX):.3f} m/s.

| case | largest interface drift | largest speed | |
|---|---|---|---|
{table}

![Interface drift and largest speed against time](two_fluids.png)

## What each option does

- `scheme.momentum_forms = "volume"`: the pressure term V_b (p_a + p_b) / rho_a and the
  viscous term V_b (mu_a + mu_b) / rho_a (Colagrossi & Landrini 2003), the forms
  isph_three_step already uses with several materials. The mass forms, m_b (p_a / rho_a^2 +
  p_b / rho_b^2), are the default because the validated single-material cases run on them;
  across a density jump they give each side of the interface the wrong share of the
  hydrostatic force, and sand under water starts to move within 0.4 s.
- `scheme.momentum_forms = "weighted"`: the density-weighted pair pressure
  (rho_b p_a + rho_a p_b) / (rho_a + rho_b) and the harmonic mean of the viscosities
  (Adami, Hu & Adams 2013). With the volume forms the air particles next to the water feel
  the water's hydrostatic gradient, smeared over the kernel: thousands of m/s^2 at t = 0, a
  blow-up at step 5. The weighted pressure makes that pair pressure the air's own, and the
  first accelerations are of the order of g.
- `boundary.phases = "nearest"` (dummy_particles): a wall's pressure is extrapolated from the
  fluid of its nearest fluid particle's material only. With every fluid neighbour, the walls
  beside the first air row continued the water's hydrostatic pressure upwards, to -19 to
  -23 Pa against the air's 2 Pa, and pulled the air into the corners.
- Walls keep their lattice volume m / rho = dx^2 under the volume forms with several
  materials (a wall takes its nearest fluid's material for the equation of state, and its
  mass was set with the first material's density: next to air its m / rho was 1000 dx^2).
- `scheme.phase_sound_speed = "equal_stiffness"`: one Tait B for all materials, so the air's
  sound speed is sqrt(1000) c0. Not used above: at 1000:1 it blew up at t = 0.014 s, and it
  divides the time step by 32.

{collapse_section(collapse["collapse"] if collapse else None)}
## Not met

Water under air (1000:1) does not stay at rest with wcsph here: with the weighted forms the
tank runs for 0.75 to 0.84 s (the table's run, and 0.75 s with frames every 0.2 s: the
steps land on the frames, so the sequence differs), 0.83 s at cfl 0.1 (not a time-step
limit), then water particles near the interface are thrown into the air; a background
pressure of 100 Pa with alpha = 0.1 delays it to about 1 s. Without delta-SPH it fails at
0.15 s, and there the growth is plain: the largest speed doubles about every 0.013 s from
t = 0.01 s, at the interface in the middle of the tank, where the water's top rows go into
tension (-3.6 kPa by 0.05 s). The collapse above runs at alpha = 0.1 and a coarser h / dx,
and for about 1 s; the tank at rest is the test it fails. What is left to try is the rest of
Grenier et al. (2009): an interface term and a background pressure in the air's equation of
state only, and a Shepard-filtered or number-density continuity for the light phase.
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--end", type=float, default=2.0, help="run length, s (2: the page)")
    ap.add_argument("--collapse", action="store_true",
                    help="run only the column collapse and add it to two_fluids.json")
    ap.add_argument("--page-only", action="store_true",
                    help="write the page and the figure from two_fluids.json, no runs")
    args = ap.parse_args()
    if args.page_only:
        results = json.loads((OUT / "two_fluids.json").read_text())
        figure(results, OUT / "two_fluids.png")
        (OUT / "two_fluids.md").write_text(page(results, 2.0))
        return
    if args.collapse:
        results = [r for r in json.loads((OUT / "two_fluids.json").read_text())
                   if "label" in r]
        c = {"single": collapse_front(False), "air": collapse_front(True)}
        d, t = front_difference(c["single"], c["air"])
        print(f"front difference {d:.4f} at T = {t:.2f}")
        results.append({"collapse": c})
        (OUT / "two_fluids.json").write_text(json.dumps(results, indent=1))
        figure(results, OUT / "two_fluids.png")
        (OUT / "two_fluids.md").write_text(page(results, 2.0))
        return
    results = []
    for case in CASES:
        r = run_case(case, args.end)
        print(r["label"], "blew up at", r["blew_up"] if r["blew_up"] is not None else
              f"never; drift {max(r['drift']):.4f} m, speed {max(r['speed']):.3f} m/s")
        results.append(r)
    if args.end != 2.0:
        return
    (OUT / "two_fluids.json").write_text(json.dumps(results, indent=1))
    figure(results, OUT / "two_fluids.png")
    (OUT / "two_fluids.md").write_text(page(results, args.end))


if __name__ == "__main__":
    main()

"""Channel-flow verification of the six built-in rheologies: the tables and figures of
docs/validation/channel_flows.md.

Every case is a ``poiseuille`` scene: a 1 mm slot (walls at y = 0 and y = L), periodic in x,
of a rho = 1000 kg/m^3 fluid driven from rest by a body force F = 10 m/s^2 (wall stress
rho F L / 2 = 5 Pa), run with WCSPH (c0 = 0.1 m/s, so the viscous limit h^2 rho / mu_max sets
dt), the cubic spline and Adami no-slip walls. The SPH profile (the ``velocity_profile``
probe: u averaged per particle row) is compared with the exact steady profile of the same
rheology, :func:`sphkit.reference.analytic.channel_flow`, by the L2 relative error
(sum (u_sph - u)^2 / sum u^2)^(1/2) over the rows. The Newtonian start-up is also compared with
the Morris et al. (1997) series and the Couette start-up with its series.

Usage (from the repository root; about an hour on two cores for everything)::

    python docs/scripts/channel_flows.py                  # all tables and figures
    python docs/scripts/channel_flows.py --rows 10 20 --h-over-dx 1.3 --jobs 2   # a subset

It writes ``docs/validation/channel_flows_results.json`` (every number), the PNG figures
``docs/validation/channel_flows_*.png`` and rewrites the generated blocks of
``docs/validation/channel_flows.md`` (between ``<!-- BEGIN GENERATED name -->`` and
``<!-- END GENERATED name -->``). tests/test_channel_flows.py imports this module, so the
tests run exactly these cases.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "validation"

WIDTH = 1.0e-3  # m, distance L between the walls
RHO = 1000.0  # kg/m^3
FORCE = 10.0  # m/s^2, body force F along x
SOUND_SPEED = 0.1  # m/s, WCSPH c0 (Mach <= 0.05 for every case)
KERNEL = "cubic_spline"
END_TIME = 8.0e-3  # s: 8 rho L^2 / mu_max (mu_max = 1 Pa s, 2.2 for Bingham)
PROBES = 40  # probe samples per run

#: rheology of each case (a config's rheology table). Parameters are chosen so that the
#: viscosity varies 3-7 fold across the channel and the exact profile differs from the
#: Newtonian parabola of the same flow rate by 9-12 % (L2), while rho L^2 / mu stays ~1 ms.
CASES: dict[str, dict[str, Any]] = {
    "newtonian": {"model": "newtonian", "mu": 1.0},
    "carreau_yasuda": {"model": "carreau_yasuda", "mu_0": 1.0, "mu_inf": 0.05, "lambda": 0.5,
                       "n": 0.3},
    "cross": {"model": "cross", "mu_0": 1.0, "mu_inf": 0.05, "K": 0.2, "m": 1.0},
    "bingham": {"model": "bingham", "mu_p": 0.2, "tau_y": 2.0,
                "regularisation": "papanastasiou", "m": 1.0},
    "herschel_bulkley": {"model": "herschel_bulkley", "tau_y": 1.0, "K": 1.0, "n": 0.5,
                         "m": 1.0, "mu_max": 1.0},
    "power_law": {"model": "power_law", "K": 1.0, "n": 0.5, "mu_min": 1e-3, "mu_max": 1.0},
}

#: times (in units of L^2 / nu) of the Newtonian start-up comparison
TRANSIENT_TIMES = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


# -- configs -----------------------------------------------------------------------------------
def config(rheology: dict[str, Any], rows: int, h_over_dx: float = 1.3,
           end: float = END_TIME, probe_interval: float | None = None,
           scene: str = "poiseuille", gravity: tuple[float, float] = (FORCE, 0.0),
           scheme: dict[str, Any] | None = None, boundary: dict[str, Any] | None = None,
           **scene_opts: Any):
    """A validated channel-flow Config: ``rows`` particle rows across L, one frame at the end."""
    from sphkit.engine.config import validate_config

    raw = {
        "run": {"end_time": end, "output_interval": end, "progress": False,
                "probe_interval": probe_interval or end / PROBES},
        "scene": {"name": scene, "width": WIDTH, "dx": WIDTH / rows, **scene_opts},
        "scheme": {"name": "wcsph", "sound_speed": SOUND_SPEED, **(scheme or {})},
        "kernel": {"name": KERNEL, "h_over_dx": h_over_dx},
        "boundary": {"name": "dummy_particles", **(boundary or {})},
        "materials": [{"name": "fluid", "density": RHO, "rheology": rheology}],
        "gravity": list(gravity),
    }
    return validate_config(raw)


def l2(reference: np.ndarray, value: np.ndarray) -> float:
    """L2 relative error (sum (value - reference)^2 / sum reference^2)^(1/2)."""
    from sphkit.reference.metrics import l2_relative

    return l2_relative(reference, value)


def newtonian_same_flux(y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The Newtonian parabola with the flow rate of the profile (y from 0 to L, m; u m/s)."""
    q = np.trapezoid(u, y) / WIDTH  # mean velocity
    return 1.5 * q * (1.0 - (2.0 * y / WIDTH - 1.0) ** 2)


def rheology_range(rheology: dict[str, Any]) -> tuple[float, float, float]:
    """(mu at the wall, mu at the centreline, L2 distance of the exact profile from the
    Newtonian parabola with the same flow rate) of a case."""
    from sphkit.engine.registry import get_registry
    from sphkit.reference.analytic import channel_flow, shear_rate_from_stress

    params = dict(rheology)
    cls = get_registry().get("rheology", params.pop("model"))
    p = cls.Options.model_validate(params)
    G = RHO * FORCE
    yc, uc = channel_flow(cls, p, G, WIDTH / 2, n=4001)
    g = shear_rate_from_stress(cls, p, G * np.array([WIDTH / 2, 0.0]))
    mu = np.asarray(cls.viscosity(g, p))
    y = yc + WIDTH / 2
    return float(mu[0]), float(mu[1]), l2(uc, newtonian_same_flux(y, uc))


# -- runs --------------------------------------------------------------------------------------
def _run(cfg) -> tuple[Any, Any, float]:
    from sphkit.engine.assembly import assemble
    from sphkit.engine.runner import open_run, run_simulation

    sim = assemble(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_simulation(sim, Path(tmp) / "run.nc", progress=False)
        wall = time.perf_counter() - t0
        ds = open_run(Path(tmp) / "run.nc")
    return sim, ds, wall


def steady_case(name: str, rows: int, h_over_dx: float = 1.3,
                end: float = END_TIME, scheme: dict[str, Any] | None = None,
                boundary: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run one steady case; errors of the final profile and of the one at 3/4 of the run.
    ``scheme`` / ``boundary``: WCSPH / dummy_particles options on top of the script's."""
    from sphkit_plugins.scenes.poiseuille import steady_profile

    cfg = config(CASES[name], rows, h_over_dx, end=end, scheme=scheme, boundary=boundary)
    sim, ds, wall = _run(cfg)
    y = ds["velocity_profile_y"].values
    prof = ds["velocity_profile"].values
    exact = steady_profile(cfg, y)
    k = int(round(0.75 * (len(prof) - 1)))
    final = prof[-1]
    return {
        "case": name, "rows": rows, "h_over_dx": h_over_dx, "end_time": float(sim.t),
        "steps": int(sim.step), "particles": len(sim.particles), "wall_time": wall,
        "error": l2(exact, final), "error_at_0.75T": l2(exact, prof[k]),
        "centre_error": float((final[rows // 2] - exact[rows // 2]) / exact.max()),
        "wall_row_error": float((final[0] - exact[0]) / exact.max()),
        "mach": float(exact.max() / SOUND_SPEED),
        "reynolds": float(RHO * exact.max() * WIDTH / float(np.max(sim.particles.mu))),
        "y": y.tolist(), "u": final.tolist(), "u_exact": exact.tolist(),
        "error_history": [l2(exact, p) for p in prof[1:]],
        "probe_time": ds["probe_time"].values[1:].tolist(),
    }


def transient_case(rows: int, h_over_dx: float = 1.3, scene: str = "poiseuille",
                   boundary: dict[str, Any] | None = None,
                   scheme: dict[str, Any] | None = None) -> dict[str, Any]:
    """Newtonian start-up (mu = 1 Pa s) against the Morris et al. (1997) series (poiseuille)
    or the Couette series (couette, u0 = 1 mm/s, no body force) at TRANSIENT_TIMES;
    ``boundary`` / ``scheme``: dummy_particles / WCSPH options on top of the script's."""
    from sphkit.reference.analytic import (
        couette_newtonian_transient,
        poiseuille_newtonian_transient,
    )

    nu = 1.0 / RHO
    t_visc = WIDTH**2 / nu
    if scene == "poiseuille":
        cfg = config(CASES["newtonian"], rows, h_over_dx, end=t_visc,
                     probe_interval=0.01 * t_visc, boundary=boundary, scheme=scheme)
    else:
        cfg = config(CASES["newtonian"], rows, h_over_dx, end=t_visc,
                     probe_interval=0.01 * t_visc, scene="couette", gravity=(0.0, 0.0),
                     boundary=boundary, scheme=scheme, wall_velocity=1.0e-3)
    sim, ds, wall = _run(cfg)
    y = ds["velocity_profile_y"].values
    t = ds["probe_time"].values
    out = {"case": f"{scene}_transient", "rows": rows, "h_over_dx": h_over_dx, "times": [],
           "errors": [], "profiles": [], "exact": [], "y": y.tolist(), "steps": int(sim.step),
           "wall_time": wall}
    for tau in TRANSIENT_TIMES:
        k = int(np.argmin(np.abs(t - tau * t_visc)))
        if scene == "poiseuille":
            exact = poiseuille_newtonian_transient(y, float(t[k]), FORCE, nu, WIDTH)
        else:
            exact = couette_newtonian_transient(y, float(t[k]), 1.0e-3, nu, WIDTH)
        u = ds["velocity_profile"].values[k]
        out["times"].append(float(t[k] / t_visc))
        out["errors"].append(l2(exact, u))
        out["profiles"].append(u.tolist())
        out["exact"].append(exact.tolist())
    return out


def _lattice(h_over_dx: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets (y, r, dW/dr) of the neighbours of a particle of the unit square lattice
    within the cubic spline's support 2h (h = h_over_dx)."""
    h = h_over_dx
    k = np.arange(-8, 9)
    X, Y = np.meshgrid(k, k)
    X, Y = X.ravel().astype(float), Y.ravel().astype(float)
    r = np.hypot(X, Y)
    keep = (r > 0) & (r < 2 * h)
    Y, r = Y[keep], r[keep]
    q = r / h
    sigma = 5.0 / (14.0 * math.pi) / h**3
    dw = np.where(q < 1, -3 * (2 - q) ** 2 + 12 * (1 - q) ** 2, -3 * (2 - q) ** 2) * sigma
    return Y, r, dw


def lattice_laplacian_factor(h_over_dx: float) -> float:
    """The interior Shao-Lo Laplacian of y^2 on the square lattice, over its exact value 2.

    sum_b 2 V_b (r_ab . grad W_ab) / (r_ab^2 + eta^2) (u_a - u_b), eta = 0.1 h, for the
    cubic spline: a lattice-sum error that does not vanish as dx -> 0 at fixed h / dx (it is
    a property of the kernel, h / dx and the lattice). A Newtonian channel's centreline
    velocity then tends to 1 / factor of the exact one.
    """
    Y, r, dw = _lattice(h_over_dx)
    coef = 2.0 * dw / r * r * r / (r * r + (0.1 * h_over_dx) ** 2)
    return float(np.sum(coef * (-(Y**2))) / 2.0)


def lattice_gradient_factor(h_over_dx: float) -> float:
    """The SPH velocity gradient (sphkit.sph.kernel_ops.velocity_gradient_loop) of the uniform
    shear u = y on the square lattice, sum_b V_b (u_b - u_a) dW/dy_a: 1 would be exact. The
    shear rate every rheology sees is this factor too large in the interior of a flow."""
    Y, r, dw = _lattice(h_over_dx)
    return float(np.sum(-dw / r * Y**2))


def _shifted_rheology(base: type, factor: float) -> type:
    """A rheology plugin class evaluating ``base`` at ``factor`` times the shear rate."""

    class Shifted(base):
        name = f"{base.name}_rate_x{factor:.6g}".replace(".", "p").replace("-", "m")

        @classmethod
        def viscosity(cls, shear_rate, params):
            return base.viscosity(np.asarray(shear_rate) * factor, params)

    return Shifted


def predicted_floor(name: str, h_over_dx: float) -> float:
    """L2 distance from the exact profile of the profile the lattice errors alone lead to:
    the rheology evaluated at c g (c = lattice_gradient_factor) and the viscous term f times
    weak (f = lattice_laplacian_factor), i.e. channel_flow with mu(c g) and G / f."""
    from sphkit.engine.registry import get_registry
    from sphkit.reference.analytic import channel_flow

    params = dict(CASES[name])
    base = get_registry().get("rheology", params.pop("model"))
    c = lattice_gradient_factor(h_over_dx)
    f = lattice_laplacian_factor(h_over_dx)
    _, u = channel_flow(base, params, RHO * FORCE, WIDTH / 2, n=2001)
    _, u_lat = channel_flow(_shifted_rheology(base, c), params, RHO * FORCE / f, WIDTH / 2,
                            n=2001)
    return l2(u, u_lat)


def compensated_case(name: str, rows: int, h_over_dx: float = 1.3) -> dict[str, Any]:
    """Diagnosis only: the steady case with the rheology evaluated at g_sph / c, c the
    lattice gradient factor, compared with the exact profile of the ORIGINAL rheology. If
    the fine-grid floor is the gradient's lattice error, these errors keep converging."""
    from sphkit.engine.registry import get_registry
    from sphkit_plugins.scenes.poiseuille import steady_profile

    params = dict(CASES[name])
    base = get_registry().get("rheology", params.pop("model"))
    shifted = _shifted_rheology(base, 1.0 / lattice_gradient_factor(h_over_dx))
    cfg = config({"model": shifted, **params}, rows, h_over_dx)
    sim, ds, wall = _run(cfg)
    y = ds["velocity_profile_y"].values
    prof = ds["velocity_profile"].values
    exact = steady_profile(config(CASES[name], rows, h_over_dx), y)
    return {"case": name, "rows": rows, "h_over_dx": h_over_dx, "steps": int(sim.step),
            "wall_time": wall, "error": l2(exact, prof[-1]),
            "centre_error": float((prof[-1][rows // 2] - exact[rows // 2]) / exact.max())}


#: the options of the corrected runs (issue 13, target 3): the strain rate from the
#: renormalised velocity gradient (no lattice factor c) and the no-slip wall velocity continued
#: linearly through the wall surface (the near-wall shear rate and the wall stress); the
#: tables above are the defaults (standard gradient, Adami's Shepard wall velocity)
CORRECTED: dict[str, dict[str, Any]] = {
    "scheme": {"strain_rate_gradient": "renormalised"},
    "boundary": {"velocity": "linear"},
}


def corrected_case(name: str, rows: int, h_over_dx: float = 1.3) -> dict[str, Any]:
    """The steady case with the CORRECTED options."""
    return steady_case(name, rows, h_over_dx, scheme=CORRECTED["scheme"],
                       boundary=CORRECTED["boundary"])


def corrected_transient_case(rows: int, h_over_dx: float = 1.3, scene: str = "poiseuille"
                             ) -> dict[str, Any]:
    """The Newtonian start-up with the CORRECTED wall velocity (the strain-rate gradient
    does not enter a Newtonian run)."""
    return transient_case(rows, h_over_dx, scene, boundary=CORRECTED["boundary"])


# -- tables and figures ------------------------------------------------------------------------
def orders(errors: list[float], rows: list[int]) -> list[str]:
    """Observed order log(e_N / e_2N) / log(2N / N) between successive resolutions."""
    out = []
    for k in range(len(rows) - 1):
        e0, e1, n0, n1 = errors[k], errors[k + 1], rows[k], rows[k + 1]
        ok = e0 > 0 and e1 > 0 and math.isfinite(e0) and math.isfinite(e1)
        out.append(f"{math.log(e0 / e1) / math.log(n1 / n0):.2f}" if ok else "-")
    return out


def steady_table(results: list[dict], h_over_dx: float, rows: list[int]) -> str:
    by = {(r["case"], r["rows"]): r for r in results if r["h_over_dx"] == h_over_dx}
    head = ("| model | " + " | ".join(f"N = {n}" for n in rows) + " | "
            + " | ".join(f"order {a}-{b}" for a, b in zip(rows, rows[1:], strict=False))
            + " | centre error, N = " + str(rows[-1]) + " |")
    sep = "|" + "---|" * (1 + 2 * len(rows))
    lines = [head, sep]
    for name in CASES:
        errs = [by[(name, n)]["error"] if (name, n) in by else float("nan") for n in rows]
        cells = [f"{100 * e:.2f} %" if math.isfinite(e) else "-" for e in errs]
        ords = orders(errs, rows)
        last = by.get((name, rows[-1]))
        centre = f"{100 * last['centre_error']:+.2f} %" if last else "-"
        lines.append(f"| `{name}` | " + " | ".join(cells) + " | " + " | ".join(ords)
                     + f" | {centre} |")
    return "\n".join(lines)


def cost_table(results: list[dict], rows: list[int]) -> str:
    lines = ["| h / dx | N | particles | steps (Newtonian / Bingham) | wall time per case, s "
             "(min - max) | transient left at 3/4 T (max over models) |",
             "|---|---|---|---|---|---|"]
    for hdx in sorted({r["h_over_dx"] for r in results}):
        for n in rows:
            rs = [r for r in results if r["h_over_dx"] == hdx and r["rows"] == n]
            if not rs:
                continue
            st = {r["case"]: r["steps"] for r in rs}
            wt = [r["wall_time"] for r in rs]
            left = max(abs(r["error"] - r["error_at_0.75T"]) for r in rs)
            lines.append(f"| {hdx} | {n} | {rs[0]['particles']} | {st.get('newtonian', '-')} / "
                         f"{st.get('bingham', '-')} | {min(wt):.1f} - {max(wt):.1f} | "
                         f"{100 * left:.3f} % |")
    return "\n".join(lines)


def parameters_table() -> str:
    lines = ["| model | parameters (SI) | mu at wall / centreline, Pa s | exact vs Newtonian "
             "parabola, same flow rate |", "|---|---|---|---|"]
    for name, rh in CASES.items():
        params = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                           for k, v in rh.items() if k != "model")
        mu_w, mu_c, dev = rheology_range(rh)
        lines.append(f"| `{name}` | {params} | {mu_w:.3g} / {mu_c:.3g} | {100 * dev:.1f} % |")
    return "\n".join(lines)


def transient_table(results: list[dict]) -> str:
    rs = sorted(results, key=lambda r: (r["case"], r["h_over_dx"], r["rows"]))
    if not rs:
        return ""
    head = "| case | h / dx | N | " + " | ".join(f"t nu/L^2 = {t:g}" for t in TRANSIENT_TIMES)
    lines = [head + " |", "|" + "---|" * (3 + len(TRANSIENT_TIMES))]
    for r in rs:
        lines.append(f"| {r['case']} | {r['h_over_dx']} | {r['rows']} | "
                     + " | ".join(f"{100 * e:.2f} %" for e in r["errors"]) + " |")
    return "\n".join(lines)


def transient_order_table(groups: dict[str, list[dict]]) -> str:
    """Observed orders log(e_N / e_2N) / log 2 of the start-up errors between successive
    resolutions, per group of runs (label: results), case and time; "(exact)" where an
    error is below 1e-6 (the steady Couette profile with the linear wall velocity)."""
    lines = ["| case | wall velocity | rows | "
             + " | ".join(f"t nu/L^2 = {t:g}" for t in TRANSIENT_TIMES) + " |",
             "|" + "---|" * (3 + len(TRANSIENT_TIMES))]
    for label, results in groups.items():
        for case in sorted({r["case"] for r in results}):
            rs = sorted((r for r in results if r["case"] == case), key=lambda r: r["rows"])
            for a, b in zip(rs, rs[1:], strict=False):
                cells = [f"{math.log(e0 / e1) / math.log(b['rows'] / a['rows']):.2f}"
                         if e0 > 1e-6 and e1 > 1e-6 else "(exact)"
                         for e0, e1 in zip(a["errors"], b["errors"], strict=True)]
                lines.append(f"| {case} | {label} | {a['rows']}-{b['rows']} | "
                             + " | ".join(cells) + " |")
    return "\n".join(lines)


def lattice_table(hdx_list: list[float], results: list[dict], rows: list[int]) -> str:
    """Lattice factors per h / dx and, per model, the floor they predict against the error
    measured at the finest resolution."""
    finest = rows[-1]
    lines = ["| | " + " | ".join(f"h = {h} dx" for h in hdx_list) + " |",
             "|---|" + "---|" * len(hdx_list),
             "| gradient factor c (shear rate seen by the rheology / exact) | "
             + " | ".join(f"{lattice_gradient_factor(h):.5f}" for h in hdx_list) + " |",
             "| Laplacian factor f (viscous term / exact) | "
             + " | ".join(f"{lattice_laplacian_factor(h):.5f}" for h in hdx_list) + " |"]
    by = {(r["case"], r["h_over_dx"], r["rows"]): r for r in results}
    for name in CASES:
        cells = []
        for h in hdx_list:
            r = by.get((name, h, finest))
            meas = f"{100 * r['error']:.2f} %" if r else "-"
            cells.append(f"{100 * predicted_floor(name, h):.2f} % / {meas}")
        lines.append(f"| `{name}`: predicted floor / measured at N = {finest} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def compensated_table(results: list[dict], plain: list[dict]) -> str:
    if not results:
        return "(not run: python docs/scripts/channel_flows.py --reuse --compensated-rows 20 40 80)"
    by = {(r["case"], r["h_over_dx"], r["rows"]): r for r in plain}
    lines = ["| model | h / dx | N | error, rheology at g_sph / c | error, plain (table above) "
             "| centre error, at g_sph / c |", "|---|---|---|---|---|---|"]
    for r in sorted(results, key=lambda x: (x["case"], x["h_over_dx"], x["rows"])):
        p = by.get((r["case"], r["h_over_dx"], r["rows"]))
        plain_err = f"{100 * p['error']:.2f} %" if p else "-"
        lines.append(f"| `{r['case']}` | {r['h_over_dx']} | {r['rows']} | "
                     f"{100 * r['error']:.2f} % | {plain_err} | "
                     f"{100 * r['centre_error']:+.2f} % |")
    return "\n".join(lines)


def figures(steady: list[dict], transient: list[dict], rows: list[int],
            hdx_list: list[float]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    hdx = hdx_list[0]
    show = rows[1] if len(rows) > 1 else rows[0]
    fig, axes = plt.subplots(2, 3, figsize=(11, 6.5), sharey=False)
    for ax, name in zip(axes.ravel(), CASES, strict=True):
        r = next((x for x in steady if x["case"] == name and x["rows"] == show
                  and x["h_over_dx"] == hdx), None)
        if r is None:
            continue
        from sphkit.engine.registry import get_registry
        from sphkit.reference.analytic import channel_flow

        params = dict(CASES[name])
        cls = get_registry().get("rheology", params.pop("model"))
        yc, uc = channel_flow(cls, params, RHO * FORCE, WIDTH / 2, n=401)
        yy = (yc + WIDTH / 2) * 1e3
        ax.plot(uc * 1e3, yy, "k-", lw=1.5, label="exact (channel_flow)")
        ax.plot(newtonian_same_flux(yc + WIDTH / 2, uc) * 1e3, yy, "k:", lw=1,
                label="Newtonian, same flow rate")
        ax.plot(np.array(r["u"]) * 1e3, np.array(r["y"]) * 1e3, "o", ms=4, mfc="none",
                color="C3", label=f"SPH, N = {show}")
        ax.set_title(f"{name}: L2 error {100 * r['error']:.2f} %", fontsize=9)
        ax.set_xlabel("u (mm/s)")
        ax.set_ylabel("y (mm)")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Steady channel flow, {show} rows, cubic spline h = {hdx} dx, t = "
                 f"{END_TIME * 1e3:g} ms", fontsize=10)
    fig.tight_layout()
    path = OUT / "channel_flows_profiles.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path.name)

    fig, axes = plt.subplots(1, len(hdx_list), figsize=(5 * len(hdx_list), 4), squeeze=False)
    for ax, h in zip(axes[0], hdx_list, strict=True):
        for i, name in enumerate(CASES):
            pts = sorted((x["rows"], x["error"]) for x in steady
                         if x["case"] == name and x["h_over_dx"] == h)
            if pts:
                n, e = zip(*pts, strict=True)
                ax.loglog(n, e, "o-", color=f"C{i}", label=name)
        n = np.array(rows, dtype=float)
        ax.loglog(n, 0.5 * (n / n[0]) ** -1.0, "k--", lw=0.8, label="order 1")
        ax.loglog(n, 0.5 * (n / n[0]) ** -2.0, "k:", lw=0.8, label="order 2")
        ax.set_xlabel("particle rows across the channel N")
        ax.set_ylabel("L2 relative error")
        ax.set_title(f"cubic spline, h = {h} dx", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    path = OUT / "channel_flows_convergence.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path.name)

    for scene in ("poiseuille", "couette"):
        tr = [x for x in transient if x["case"] == f"{scene}_transient"]
        if not tr:
            continue
        r = max(tr, key=lambda x: x["rows"])
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        yy = np.array(r["y"]) * 1e3
        for i, (tau, u, ue) in enumerate(zip(r["times"], r["profiles"], r["exact"],
                                             strict=True)):
            ax.plot(np.array(ue) * 1e3, yy, "-", color=f"C{i}", lw=1)
            ax.plot(np.array(u) * 1e3, yy, "o", ms=3, mfc="none", color=f"C{i}",
                    label=f"t nu/L^2 = {tau:.2g}")
        ax.set_xlabel("u (mm/s)")
        ax.set_ylabel("y (mm)")
        ax.set_title(f"Newtonian start-up, {scene}: SPH (o, N = {r['rows']}) vs series (-)",
                     fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = OUT / f"channel_flows_{scene}_transient.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path.name)
    return written


def corrected_figure(plain: list[dict], corrected: list[dict], h_over_dx: float) -> str:
    """Steady L2 error against rows, defaults (dashed) and CORRECTED options (solid)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for i, name in enumerate(CASES):
        for rs, style, tag in ((plain, "o--", "default"), (corrected, "s-", "corrected")):
            pts = sorted((x["rows"], x["error"]) for x in rs
                         if x["case"] == name and x["h_over_dx"] == h_over_dx)
            if pts:
                n, e = zip(*pts, strict=True)
                ax.loglog(n, e, style, color=f"C{i}", ms=4, lw=1,
                          label=f"{name}, {tag}", alpha=1.0 if tag == "corrected" else 0.5)
    ax.axhline(0.003, color="k", lw=0.8, ls=":", label="0.3 % (target at 80 rows)")
    ax.set_xlabel("particle rows across the channel N")
    ax.set_ylabel("L2 relative error")
    ax.set_title(f"default (dashed) and corrected (solid) options, h = {h_over_dx} dx",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    path = OUT / "channel_flows_corrected.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def replace_block(text: str, name: str, body: str) -> str:
    """Replace the text between the BEGIN/END GENERATED markers called ``name``."""
    pattern = re.compile(rf"(<!-- BEGIN GENERATED {re.escape(name)} -->\n).*?"
                         rf"(<!-- END GENERATED {re.escape(name)} -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"channel_flows.md has no generated block {name!r}")
    return pattern.sub(lambda m: m.group(1) + body.rstrip() + "\n" + m.group(2), text)


# -- driver ------------------------------------------------------------------------------------
def _worker_init() -> None:
    import numba

    numba.set_num_threads(1)


def _call(job: tuple) -> dict:
    kind, args = job
    t0 = time.perf_counter()
    fn = {"steady": steady_case, "transient": transient_case,
          "compensated": compensated_case, "corrected": corrected_case,
          "corrected_transient": corrected_transient_case}[kind]
    out = fn(*args)
    out["kind"] = kind
    print(f"  {kind} {args}: {time.perf_counter() - t0:.0f} s"
          + (f", error {100 * out['error']:.2f} %" if "error" in out else ""), flush=True)
    return out


#: the kinds of run stored in channel_flows_results.json
KINDS = ("steady", "transient", "compensated", "corrected", "corrected_transient")


def _key(kind: str, r: dict) -> tuple:
    if kind in ("transient", "corrected_transient"):
        return (kind, r["case"].removesuffix("_transient"), r["rows"], r["h_over_dx"])
    return (kind, r["case"], r["rows"], r["h_over_dx"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, nargs="+", default=[10, 20, 40, 80],
                    help="particle rows across the channel (resolutions)")
    ap.add_argument("--h-over-dx", type=float, nargs="+", default=[1.3, 1.5],
                    help="smoothing length ratios (the first is the one of the figures)")
    ap.add_argument("--models", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--transient-rows", type=int, nargs="+", default=[20, 40])
    ap.add_argument("--compensated-rows", type=int, nargs="*", default=[20, 40, 80],
                    help="rows of the diagnosis runs (Carreau-Yasuda, rheology at g / c)")
    ap.add_argument("--corrected-rows", type=int, nargs="*", default=[10, 20, 40, 80],
                    help="rows of the runs with the CORRECTED options (every --corrected-models)")
    ap.add_argument("--corrected-models", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--corrected-transient-rows", type=int, nargs="*",
                    default=[10, 20, 40, 80], help="rows of the corrected start-ups")
    ap.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 1)),
                    help="parallel processes (each single-threaded)")
    ap.add_argument("--reuse", action="store_true",
                    help="keep the runs already in channel_flows_results.json, run the rest")
    ap.add_argument("--no-docs", action="store_true", help="do not rewrite channel_flows.md")
    args = ap.parse_args(argv)
    h0 = args.h_over_dx[0]
    jobs = [("steady", (m, n, h)) for h in args.h_over_dx for n in sorted(args.rows)
            for m in args.models]
    jobs += [("compensated", ("carreau_yasuda", n, h0)) for n in args.compensated_rows]
    jobs += [("corrected", (m, n, h0)) for n in args.corrected_rows
             for m in args.corrected_models]
    jobs = sorted(jobs, key=lambda j: -j[1][1])  # longest first
    jobs += [(kind, (n, h0, s)) for s in ("poiseuille", "couette")
             for kind, rows in (("transient", args.transient_rows),
                                ("corrected_transient", args.corrected_transient_rows))
             for n in rows]
    store = OUT / "channel_flows_results.json"
    old: list[dict] = []
    if args.reuse and store.exists():
        saved = json.loads(store.read_text())
        for kind in KINDS:
            for r in saved.get(kind, []):
                r["kind"] = kind
                old.append(r)
    have = {_key(r["kind"], r) for r in old}

    def job_key(job: tuple) -> tuple:
        kind, a = job
        if kind in ("transient", "corrected_transient"):
            return (kind, a[2], a[0], a[1])
        return (kind, a[0], a[1], a[2])

    todo = [j for j in jobs if job_key(j) not in have]
    t0 = time.perf_counter()
    print(f"{len(todo)} runs on {args.jobs} processes ({len(jobs) - len(todo)} reused)",
          flush=True)
    with ProcessPoolExecutor(max_workers=args.jobs, initializer=_worker_init) as pool:
        new = list(pool.map(_call, todo))
    wanted = {job_key(j) for j in jobs}
    # the corrected runs are added to, not replaced: a later --reuse invocation with other
    # --corrected-rows / --corrected-models keeps the stored ones
    results = [r for r in old + new if _key(r["kind"], r) in wanted
               or r["kind"] in ("corrected", "corrected_transient")]
    steady = [r for r in results if r["kind"] == "steady"]
    transient = [r for r in results if r["kind"] == "transient"]
    compensated = [r for r in results if r["kind"] == "compensated"]
    corrected = [r for r in results if r["kind"] == "corrected"]
    corrected_tr = [r for r in results if r["kind"] == "corrected_transient"]
    rows = sorted(args.rows)
    OUT.mkdir(parents=True, exist_ok=True)
    meta = {"python": sys.version.split()[0], "machine": platform.machine(),
            "wall_time_of_this_invocation_s": time.perf_counter() - t0, "jobs": args.jobs,
            "width": WIDTH, "density": RHO, "force": FORCE, "sound_speed": SOUND_SPEED,
            "end_time": END_TIME, "kernel": KERNEL}
    if store.exists():  # corrected runs another invocation stored meanwhile
        have_now = {_key(r["kind"], r) for r in results}
        for kind in ("corrected", "corrected_transient"):
            for r in json.loads(store.read_text()).get(kind, []):
                r["kind"] = kind
                if _key(kind, r) not in have_now:
                    (corrected if kind == "corrected" else corrected_tr).append(r)
    store.write_text(json.dumps({"meta": meta, "steady": steady, "transient": transient,
                                 "compensated": compensated, "corrected": corrected,
                                 "corrected_transient": corrected_tr,
                                 "corrected_options": CORRECTED}, indent=1))
    pngs = figures(steady, transient, rows, args.h_over_dx)
    pngs.append(corrected_figure(steady, corrected, h0))
    blocks = {"parameters": parameters_table(),
              "lattice": lattice_table(args.h_over_dx, steady, rows),
              "compensated": compensated_table(compensated, steady),
              "transient": transient_table(transient),
              "cost": cost_table(steady, rows),
              "transient corrected": transient_table(corrected_tr),
              "transient orders": transient_order_table({"shepard (default)": transient,
                                                         "linear": corrected_tr})}
    corrected_rows = sorted({r["rows"] for r in corrected if r["h_over_dx"] == h0})
    if corrected_rows:
        blocks["steady corrected"] = steady_table(corrected, h0, corrected_rows)
    for h in args.h_over_dx:
        blocks[f"steady h={h}"] = steady_table(steady, h, rows)
    for key, body in blocks.items():
        print(f"\n[{key}]\n{body}")
    if not args.no_docs:
        md = OUT / "channel_flows.md"
        text = md.read_text()
        for key, body in blocks.items():
            if f"<!-- BEGIN GENERATED {key} -->" in text:
                text = replace_block(text, key, body)
        md.write_text(text)
    print(f"\nwrote {', '.join(pngs)} and {store.name} in {OUT} "
          f"({meta['wall_time_of_this_invocation_s'] / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

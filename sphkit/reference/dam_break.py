"""Dam-break statistics for self-convergence (issue 13, target 2): a mass-quantile surge
front, the filtered pressure on the downstream wall, and the differences between runs at
successive resolutions.

Variables are Koshizuka & Oka's: T = t sqrt(2 g / L), Z = x / L, with L the initial column
width; pressures are over rho0 g H (H the initial column height).

Why a second front. The scene's ``front`` probe is the furthest fluid particle plus dx/2, a
maximum over particles: a single particle that runs ahead of the tip moves it by up to a
particle spacing or more, so its differences between resolutions are those of a noisy,
first-order statistic and need not shrink by 2^p per halving. :func:`mass_front` is the
position beyond which a fixed fraction q of the fluid mass lies, each particle's mass spread
over a slab dx wide centred on it; it is a functional of the mass distribution (the
continuum value exists and is the same at every resolution), it is exactly L (1 - q) on the
initial lattice at any dx, and it trails the tip by the length of the thinnest q of the
fluid.
"""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

MASS_FRACTION = 0.01  # default q of mass_front: the 1 % of the fluid mass furthest out
PRESSURE_WINDOW = 0.2  # default width of the wall pressure's running mean, in T units


def mass_front(x: np.ndarray, mass: np.ndarray, dx: float, q: float = MASS_FRACTION,
               iterations: int = 60) -> float:
    """The x (m) beyond which the fraction ``q`` of the mass lies, each particle's mass
    spread uniformly over [x_i - dx/2, x_i + dx/2] (so the cumulative mass is continuous and
    piecewise linear); found by bisection to (x_max - x_min + dx) 2^-iterations. Arrays of
    the fluid particles' x (m) and mass (kg/m); ``dx`` the initial spacing (m)."""
    if not 0.0 < q < 1.0:
        raise ValueError(f"q = {q!r}: must be a mass fraction in (0, 1)")
    x = np.asarray(x, dtype=float)
    m = np.asarray(mass, dtype=float)
    target = (1.0 - q) * m.sum()
    lo, hi = float(x.min()) - 0.5 * dx, float(x.max()) + 0.5 * dx
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        below = float(np.sum(m * np.clip((mid - x) / dx + 0.5, 0.0, 1.0)))
        if below < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def running_mean(t: np.ndarray, f: np.ndarray, width: float) -> np.ndarray:
    """Centred running mean of f(t) over windows of ``width`` (units of t), by the
    trapezoidal integral of the linear interpolant; NaN where the window leaves [t0, t_end].
    ``t`` increasing."""
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    a, b = t - 0.5 * width, t + 0.5 * width
    out = (np.interp(b, t, cum) - np.interp(a, t, cum)) / width
    out[(a < t[0] - 1e-12) | (b > t[-1] + 1e-12)] = np.nan
    return out


def _scene(ds: xr.Dataset) -> dict:
    return json.loads(ds.attrs["config"])["scene"]


def statistics(ds: xr.Dataset, q: float = MASS_FRACTION, window: float = PRESSURE_WINDOW,
               g: float = 9.81) -> dict[str, list[float]]:
    """The series of one dam-break run in KO variables: ``T`` and ``front`` (the scene's
    furthest-particle probe, Z) at the probe times; ``T_frame`` and ``front_mass``
    (:func:`mass_front` with ``q``, Z) at the frames; ``p_wall`` (the run's ``p_wall`` point
    probe over rho0 g H, NaN-free: zero where no fluid reaches it) and ``p_wall_mean`` (its
    centred running mean over ``window`` in T) at the probe times, if the run has it."""
    scene = _scene(ds)
    L, H, dx = scene["column_width"], scene["column_height"], scene["dx"]
    scale = math.sqrt(2.0 * g / L)
    fluid = ds["kind"].values == "fluid"
    mass = ds["mass"].values[fluid]
    xs = ds["x"].values[:, fluid]
    out = {"T": (ds["probe_time"].values * scale).tolist(),
           "front": (ds["front"].values / L).tolist(),
           "T_frame": (ds["time"].values * scale).tolist(),
           "front_mass": [mass_front(row, mass, dx, q) / L for row in xs]}
    if "p_wall" in ds:
        rho0 = float(json.loads(ds.attrs["config"])["materials"][0]["density"])
        p = np.nan_to_num(ds["p_wall"].values.reshape(ds.sizes["probe_time"], -1)[:, 0])
        p = p / (rho0 * g * H)
        out["p_wall"] = p.tolist()
        out["p_wall_mean"] = running_mean(np.asarray(out["T"]), p, window).tolist()
    return out


def successive_differences(runs: dict[int, tuple[np.ndarray, np.ndarray]],
                           window: tuple[float, float], step: float = 0.01) -> list[dict]:
    """For runs at L/n (``runs[n] = (T, f)``), the largest |f(L/n') - f(L/n)| between each
    pair of successive resolutions n < n' over ``window`` in T, on a grid of ``step``,
    cut at the end of the shorter series of the pair (a run that stopped early):
    ``{"pair": (n, n'), "max": ..., "at": T of the max, "mean": mean |difference|,
    "until": the grid's last T}``."""
    ns = sorted(runs)
    out = []
    for a, b in zip(ns, ns[1:], strict=False):
        end = min(window[1], float(runs[a][0][-1]), float(runs[b][0][-1]))
        grid = np.arange(window[0], end + 0.5 * step, step)
        grid = grid[grid <= end + 1e-12]
        d = np.abs(np.interp(grid, *runs[b]) - np.interp(grid, *runs[a]))
        k = int(np.nanargmax(d))
        out.append({"pair": (a, b), "max": float(d[k]), "at": float(grid[k]),
                    "mean": float(np.nanmean(d)), "until": float(grid[-1])})
    return out


def ratios(differences: list[dict]) -> list[float]:
    """Each pair's largest difference over the next finer pair's (>= 1.5 is the target)."""
    return [a["max"] / b["max"] for a, b in zip(differences, differences[1:], strict=False)]

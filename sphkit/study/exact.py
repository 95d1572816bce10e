"""Exact solutions as named study references: ``reference = { exact = "<name>", probe = ... }``.

Each named solution knows the scenes it applies to, the probe it compares by default, the
conditions under which it is exact (checked against every case's config before anything
runs: a Newtonian fluid for the start-up flows, a driving force, ...), and how to evaluate it
from a case's resolved config with the closed forms of :mod:`sphkit.reference.analytic`.
No hand-made reference file is involved: the exact values are computed per case (its
viscosity, geometry and probe points), so cases with different dx or viscosity are each
compared with their own exact solution.

Comparison forms (``form``):

- ``series``: a scalar per probe sample against time (s). For ``kinetic_energy`` the probe
  itself; for the centre-line solutions the velocity profile interpolated linearly at the
  channel's centre line at every sample.
- ``profile``: a vector probe over its points' y at one probe time (``time``, default the last
  sample with data).
- ``points``: a vector probe at every sample (or at ``time``) against a steady solution.

SI units throughout.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from sphkit.reference import analytic

Form = Literal["series", "profile", "points"]


class NoExactSolutionError(ValueError):
    """The case's config is outside the conditions under which a named solution is exact."""


@dataclass(frozen=True)
class ExactSolution:
    """A named exact solution: where it applies and how to evaluate it for a case."""

    name: str
    scenes: tuple[str, ...]
    probe: str
    form: Form
    #: whether the probe compared is a vector probe (over points) or a scalar series
    vector: bool
    description: str
    #: raises NoExactSolutionError (saying why) if the config is outside the solution's conditions
    check: Callable[[Any], None]
    #: ``evaluate(config, t, y) -> values``: t (s) the sample times (series) or one time;
    #: y (m) the probe points' y (profile / points forms; None for series)
    evaluate: Callable[[Any, np.ndarray, np.ndarray | None], np.ndarray]


# -- what a case's config says --------------------------------------------------------------
def _fluid(cfg: Any) -> Any:
    return cfg.material(cfg.scene.options.material)


def _nu(cfg: Any, what: str) -> float:
    """Kinetic viscosity (m^2/s) of the scene's fluid; NoExactSolutionError if not Newtonian."""
    mat = _fluid(cfg)
    mu = mat.rheology.cls.constant_viscosity(mat.rheology.options)
    if mu is None or not mu > 0:
        raise NoExactSolutionError(f"{what} is exact for a Newtonian fluid; material {mat.name!r} "
                              f"has rheology {mat.rheology.name!r}")
    return float(mu) / float(mat.density)


def _scene(cfg: Any, names: tuple[str, ...], what: str) -> None:
    if cfg.scene.name not in names:
        raise NoExactSolutionError(f"{what} is the exact solution of scene "
                              + " or ".join(repr(n) for n in names)
                              + f", not of scene {cfg.scene.name!r}")


def _channel(cfg: Any) -> tuple[float, float, float]:
    """(width L, centre line y_c, half-width) of a channel scene (m)."""
    o = cfg.scene.options
    L = float(o.width)
    if getattr(o, "top", "wall") == "free_surface":
        return L, L, L
    return L, 0.5 * L, 0.5 * L


def _force(cfg: Any, what: str) -> float:
    F = float(cfg.gravity[0])
    if F == 0.0:
        raise NoExactSolutionError(f"{what} needs a driving body force: gravity[0] = 0 gives "
                                   "u = 0, against which no relative error is defined")
    return F


# -- the solutions ------------------------------------------------------------------------------
def _tg_check(cfg: Any) -> None:
    _scene(cfg, ("taylor_green",), "taylor_green_kinetic_energy")
    _nu(cfg, "taylor_green_kinetic_energy")


def _tg(cfg: Any, t: np.ndarray, y: np.ndarray | None) -> np.ndarray:
    """0.25 U^2 exp(-16 pi^2 nu t / L^2): the mean kinetic energy per unit mass (m^2/s^2)."""
    o = cfg.scene.options
    U, L = float(o.velocity), float(o.length)
    nu = _nu(cfg, "taylor_green_kinetic_energy")
    return U**2 * analytic.taylor_green_kinetic_energy(np.asarray(t) * U / L, U * L / nu)


def _poiseuille_check(cfg: Any) -> None:
    what = "poiseuille_centreline"
    _scene(cfg, ("poiseuille",), what)
    if cfg.scene.options.top != "wall":
        raise NoExactSolutionError(f"{what} is the start-up of a closed channel (scene.top = "
                              f"'wall'); got top = {cfg.scene.options.top!r}")
    _nu(cfg, what)
    _force(cfg, what)


def _poiseuille(cfg: Any, t: np.ndarray, y: np.ndarray | None) -> np.ndarray:
    """Centre-line speed (m/s) of start-up Poiseuille flow (Morris et al. 1997)."""
    L, yc, _ = _channel(cfg)
    nu, F = _nu(cfg, ""), float(cfg.gravity[0])
    return np.asarray([analytic.poiseuille_newtonian_transient(np.array([yc]), float(tk), F,
                                                                nu, L)[0]
                       for tk in np.atleast_1d(t)])


def _couette_check(cfg: Any) -> None:
    what = "couette_centreline"
    _scene(cfg, ("couette",), what)
    _nu(cfg, what)
    if float(cfg.gravity[0]) != 0.0:
        raise NoExactSolutionError(f"{what} is the start-up of plain Couette flow; gravity[0] = "
                              f"{cfg.gravity[0]} adds a body force")
    if float(cfg.scene.options.wall_velocity) == 0.0:
        raise NoExactSolutionError(f"{what} needs a moving plate (scene.wall_velocity = 0)")


def _couette(cfg: Any, t: np.ndarray, y: np.ndarray | None) -> np.ndarray:
    """Centre-line speed (m/s) of start-up Couette flow (Morris et al. 1997)."""
    L, yc, _ = _channel(cfg)
    nu, u0 = _nu(cfg, ""), float(cfg.scene.options.wall_velocity)
    return np.asarray([analytic.couette_newtonian_transient(np.array([yc]), float(tk), u0,
                                                             nu, L)[0]
                       for tk in np.atleast_1d(t)])


def _hydrostatic_check(cfg: Any) -> None:
    _scene(cfg, ("hydrostatic_tank",), "hydrostatic_pressure")
    if float(cfg.gravity[1]) == 0.0:
        raise NoExactSolutionError("hydrostatic_pressure needs gravity[1] != 0 (p = 0 otherwise)")


def _hydrostatic(cfg: Any, t: np.ndarray, y: np.ndarray | None) -> np.ndarray:
    """rho g (H - y) (Pa) at the probe points, H the fluid depth."""
    assert y is not None
    return analytic.hydrostatic_pressure(y, float(_fluid(cfg).density),
                                         abs(float(cfg.gravity[1])),
                                         float(cfg.scene.options.depth))


def _bingham_check(cfg: Any) -> None:
    what = "bingham_plug"
    _scene(cfg, ("poiseuille",), what)
    mat = _fluid(cfg)
    if mat.rheology.name != "bingham":
        raise NoExactSolutionError(f"{what} is the ideal-Bingham channel profile; material "
                              f"{mat.name!r} has rheology {mat.rheology.name!r} (use "
                              "exact = 'channel_profile' for any rheology)")
    _force(cfg, what)


def _bingham(cfg: Any, t: np.ndarray, y: np.ndarray | None) -> np.ndarray:
    """Steady ideal-Bingham profile (m/s) with its plug, at the probe points' y."""
    assert y is not None
    _, yc, half = _channel(cfg)
    mat = _fluid(cfg)
    o = mat.rheology.options
    G = float(mat.density) * float(cfg.gravity[0])
    u = analytic.bingham_channel(np.asarray(y) - yc, abs(G), float(o.tau_y), float(o.mu_p),
                                 half)
    return math.copysign(1.0, G) * u


def _profile_check(cfg: Any) -> None:
    what = "channel_profile"
    _scene(cfg, ("poiseuille", "couette"), what)
    if cfg.scene.name == "poiseuille":
        _force(cfg, what)
    elif float(cfg.gravity[0]) != 0.0:
        _nu(cfg, "channel_profile of a couette scene with a body force")


def _profile(cfg: Any, t: np.ndarray, y: np.ndarray | None) -> np.ndarray:
    """Steady channel profile (m/s) of the fluid's own rheology at the probe points' y:
    :func:`sphkit.reference.analytic.channel_flow` (poiseuille); u0 y / L, plus
    F y (L - y) / (2 nu) for a Newtonian fluid with a body force (couette)."""
    assert y is not None
    y = np.asarray(y, dtype=float)
    L, yc, half = _channel(cfg)
    mat = _fluid(cfg)
    F = float(cfg.gravity[0])
    if cfg.scene.name == "couette":
        u = float(cfg.scene.options.wall_velocity) * y / L
        return u if F == 0.0 else u + F * y * (L - y) / (2.0 * _nu(cfg, ""))
    ys, us = analytic.channel_flow(mat.rheology.cls, mat.rheology.options,
                                   float(mat.density) * F, half, n=8001)
    return np.interp(y - yc, ys, us)


SOLUTIONS: Mapping[str, ExactSolution] = MappingProxyType({s.name: s for s in (
    ExactSolution("taylor_green_kinetic_energy", ("taylor_green",), "kinetic_energy",
                  "series", False, "mean kinetic energy per unit mass of the decaying vortex",
                  _tg_check, _tg),
    ExactSolution("poiseuille_centreline", ("poiseuille",), "velocity_profile", "series",
                  True, "centre-line speed of start-up Poiseuille flow (Newtonian)",
                  _poiseuille_check, _poiseuille),
    ExactSolution("couette_centreline", ("couette",), "velocity_profile", "series",
                  True, "centre-line speed of start-up Couette flow (Newtonian)",
                  _couette_check, _couette),
    ExactSolution("hydrostatic_pressure", ("hydrostatic_tank",), "pressure", "points",
                  True, "rho g (H - y) at the pressure probe points", _hydrostatic_check,
                  _hydrostatic),
    ExactSolution("bingham_plug", ("poiseuille",), "velocity_profile", "profile",
                  True, "steady ideal-Bingham channel profile with its plug", _bingham_check,
                  _bingham),
    ExactSolution("channel_profile", ("poiseuille", "couette"), "velocity_profile",
                  "profile", True, "steady channel profile of the fluid's own rheology",
                  _profile_check, _profile),
)})
"""The named exact solutions, by name."""


# -- comparing a case of a study dataset ----------------------------------------------------------
@lru_cache(maxsize=256)
def _config(text: str, source: str | None) -> Any:
    from sphkit.engine.config import validate_config

    return validate_config(json.loads(text), source=source)


def case_config(ds: Any, i: int) -> Any:
    """The validated Config of case ``i`` of a study dataset (from its stored JSON)."""
    source = json.loads(ds.attrs.get("study", "{}")).get("base")
    return _config(str(ds["config"].values[i]), source)


def _point_y(ds: Any, probe: str, i: int) -> np.ndarray:
    for name in (f"{probe}_y", f"{probe}_x"):  # (x, y) pairs: y; points over one axis: it
        if name in ds:
            c = ds[name]
            return (c.isel(case=i) if "case" in c.dims else c).values.astype(float)
    return np.arange(ds.sizes[f"{probe}_point"], dtype=float)


def _last_sample(values: np.ndarray) -> int | None:
    rows = np.flatnonzero(np.isfinite(values.reshape(values.shape[0], -1)).any(axis=1))
    return int(rows[-1]) if rows.size else None


def compare_exact(ds: Any, i: int, name: str, probe: str, time: float | None,
                  time_index: Callable[[Any, float], int | None]
                  ) -> tuple[np.ndarray, np.ndarray] | None:
    """(exact values, case values) of case ``i`` for solution ``name`` on ``probe``, or None
    if the case has no sample to compare (e.g. no sample at ``time``)."""
    sol = SOLUTIONS[name]
    cfg = case_config(ds, i)
    t = ds["probe_time"].values.astype(float)
    vals = ds[probe].isel(case=i).values.astype(float)
    if sol.form == "series":
        if vals.ndim == 1:
            return sol.evaluate(cfg, t, None), vals
        y = _point_y(ds, probe, i)
        _, yc, _ = _channel(cfg)
        order = np.argsort(y)
        centre = np.full(t.shape, np.nan)
        for k in range(t.size):  # a few hundred samples, each a 1-D interpolation
            ok = np.isfinite(vals[k][order])
            if ok.sum() >= 2:
                centre[k] = np.interp(yc, y[order][ok], vals[k][order][ok])
        return sol.evaluate(cfg, t, None), centre
    y = _point_y(ds, probe, i)
    if time is None and sol.form == "points":
        exact = sol.evaluate(cfg, t, y)
        return np.broadcast_to(exact, vals.shape).ravel(), vals.ravel()
    k = _last_sample(vals) if time is None else time_index(ds, time)
    if k is None:
        return None
    return sol.evaluate(cfg, t[k:k + 1], y), vals[k]


__all__ = ["ExactSolution", "NoExactSolutionError", "SOLUTIONS", "case_config", "compare_exact"]

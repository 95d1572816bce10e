"""Analytic and semi-analytic reference solutions for verification.

* :func:`channel_flow` — the steady plane-channel profile of ANY rheology plugin, from the
  momentum balance tau(y) = G |y| and the plugin's own constitutive law (so a third-party
  rheology gets an exact reference for free).
* Closed forms used as cross-checks and as references for the validation scenes:
  :func:`poiseuille_newtonian_transient`, :func:`couette_newtonian_transient`,
  :func:`power_law_channel`, :func:`bingham_channel`, :func:`hydrostatic_pressure`,
  :func:`hydrostatic_pressure_tait`,
  :func:`taylor_green_kinetic_energy`, :func:`ritter_depth`.

SI units throughout: m, s, Pa, Pa s, kg/m^3.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sphkit.api.plugins import Options, Rheology

#: Gauss-Legendre nodes per sub-interval in :func:`channel_flow`
_GAUSS_NODES = 8
#: sub-intervals per output interval in :func:`channel_flow`
_SUBDIVIDE = 4
#: geometric refinement levels of the first interval (y = 0), where g may be singular
_GRADED_LEVELS = 40
#: bracket growth factor and limits of the shear-rate inversion (1/s)
_GROW = 1e3
_G_MIN, _G_MAX = 1e-300, 1e300
#: exponent cap of the Morris / Couette series: exp(-37) < 1e-16
_SERIES_DECAY = 37.0
_SERIES_MAX_TERMS = 100_000
_SERIES_CHUNK = 2_000


# -- steady channel flow of any rheology -------------------------------------------------------
def _validated(rheology_cls: type[Rheology], params: Options | Mapping[str, Any]) -> Options:
    if isinstance(params, Options):
        return params
    return rheology_cls.Options.model_validate(dict(params))


def shear_rate_from_stress(rheology_cls: type[Rheology], params: Options | Mapping[str, Any],
                           tau: np.ndarray) -> np.ndarray:
    """The shear rate g >= 0 (1/s, gamma_dot) with mu(g) g = tau, for shear stresses tau (Pa).

    tau = 0 gives g = 0. The stress mu(g) g is assumed to increase with g (true of every
    physical generalised-Newtonian law with mu > 0); the root is bracketed by growing a
    bracket geometrically from tau / mu(0) and then bisected in log g to double precision
    (vectorised: all stresses at once).
    """
    p = _validated(rheology_cls, params)
    tau = np.abs(np.asarray(tau, dtype=np.float64))
    flat = tau.ravel()
    g = np.zeros_like(flat)
    active = flat > 0.0
    if not active.any():
        return g.reshape(tau.shape)
    t = flat[active]

    def stress(rate: np.ndarray) -> np.ndarray:
        return np.asarray(rheology_cls.viscosity(rate, p), dtype=np.float64) * rate

    mu0 = float(np.asarray(rheology_cls.viscosity(np.zeros(1), p))[0])
    guess = np.clip(t / mu0, _G_MIN, _G_MAX)
    lo, hi = guess.copy(), guess.copy()
    for _ in range(400):  # grow until stress(hi) >= t and stress(lo) <= t
        up = stress(hi) < t
        down = stress(lo) > t
        if not (up.any() or down.any()):
            break
        if (up & (hi >= _G_MAX)).any() or (down & (lo <= _G_MIN)).any():
            raise ValueError(f"{rheology_cls.name}: could not bracket the shear rate for "
                             f"stresses up to {t.max()!r} Pa (is mu(g) g increasing?)")
        hi[up] = np.minimum(hi[up] * _GROW, _G_MAX)
        lo[down] = np.maximum(lo[down] / _GROW, _G_MIN)
    lo_log, hi_log = np.log(lo), np.log(hi)
    for _ in range(200):
        if np.all(hi_log - lo_log <= 4e-16 * np.maximum(1.0, np.abs(hi_log))):
            break
        mid_log = 0.5 * (lo_log + hi_log)
        below = stress(np.exp(mid_log)) < t
        lo_log = np.where(below, mid_log, lo_log)
        hi_log = np.where(below, hi_log, mid_log)
    g[active] = np.exp(0.5 * (lo_log + hi_log))
    return g.reshape(tau.shape)


def _composite_gauss(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (n_intervals, k) and weights of k-point Gauss-Legendre on each edge interval."""
    x, w = np.polynomial.legendre.leggauss(_GAUSS_NODES)
    a, b = edges[:-1, None], edges[1:, None]
    half = 0.5 * (b - a)
    return a + half * (x + 1.0), half * w


def channel_flow(rheology_cls: type[Rheology], params: Options | Mapping[str, Any], G: float,
                 half_width: float, n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """Steady, fully developed plane channel flow of a generalised-Newtonian fluid.

    Walls at y = +-half_width (m), centreline y = 0, driving force per unit volume G (Pa/m):
    G = -dp/dx for a pressure-driven channel, G = rho F for a body force F (m/s^2), or their
    sum. The momentum balance gives the shear stress tau(y) = G |y| (Pa); the rheology's
    constitutive law tau = mu(g) g is inverted for the shear rate g(y) = |du/dy| (1/s; the
    engineering rate gamma_dot, as the core passes it, so a plugin's ``shear_rate``
    convention is honoured), and with no slip

        u(y) = integral from |y| to half_width of g(s) ds      (m/s).

    The integral is composite 8-point Gauss-Legendre on 4 sub-intervals per output interval,
    with the interval at the centreline refined geometrically (g may be singular there, e.g.
    g ~ |y|^(2/3) for a power law with n = 1.5): the result is exact to ~1e-12 relative for a
    smooth g(y). Works for any rheology plugin class; ``params`` is its Options instance or a
    dict of config values.

    Returns ``(y, u)``: n points from -half_width to half_width (m) and the velocity (m/s);
    u changes sign with G.
    """
    if not (half_width > 0.0 and math.isfinite(half_width)):
        raise ValueError(f"half_width = {half_width!r} m must be a positive number")
    if not math.isfinite(G):
        raise ValueError(f"G = {G!r} Pa/m must be finite")
    if n < 2:
        raise ValueError(f"n = {n} must be at least 2")
    p = _validated(rheology_cls, params)
    y = np.linspace(-half_width, half_width, n)
    y = 0.5 * (y - y[::-1])  # exactly antisymmetric, so u is exactly symmetric
    y[0], y[-1] = -half_width, half_width
    if G == 0.0:
        return y, np.zeros(n)
    dist, inverse = np.unique(np.minimum(np.abs(y), half_width), return_inverse=True)
    # integration edges: output points (sorted |y|, with 0), each split in _SUBDIVIDE parts
    pts = np.unique(np.concatenate([[0.0], dist, [half_width]]))
    frac = np.linspace(0.0, 1.0, _SUBDIVIDE + 1)[:-1]
    fine = (pts[:-1, None] + (pts[1:] - pts[:-1])[:, None] * frac).ravel()
    first = fine[1] if fine.size > 1 else half_width
    graded = first * 2.0 ** -np.arange(_GRADED_LEVELS, 0, -1)
    edges = np.unique(np.concatenate([[0.0], graded, fine, [half_width]]))
    nodes, weights = _composite_gauss(edges)
    g = shear_rate_from_stress(rheology_cls, p, abs(G) * nodes)
    pieces = (g * weights).sum(axis=1)  # integral of g over each [edges[i], edges[i+1]]
    # u at each edge = sum of the pieces above it
    u_edges = np.concatenate([np.cumsum(pieces[::-1])[::-1], [0.0]])
    u_dist = u_edges[np.searchsorted(edges, dist)]
    u = math.copysign(1.0, G) * u_dist[inverse].reshape(y.shape)
    return y, u


# -- closed forms ------------------------------------------------------------------------------
def _series_terms(decay_per_k2: float) -> int:
    """Terms after which exp(-k^2 s) < e^-37 ~ 1e-16 (capped), for s = decay_per_k2 >= 0."""
    if decay_per_k2 <= 0.0:
        return _SERIES_MAX_TERMS
    return int(min(_SERIES_MAX_TERMS, max(8, math.ceil(math.sqrt(_SERIES_DECAY / decay_per_k2)))))


def poiseuille_newtonian_transient(y: np.ndarray, t: float, F: float, nu: float,
                                   L: float) -> np.ndarray:
    """Start-up plane Poiseuille flow of a Newtonian fluid (Morris, Fox & Zhu 1997, JCP 136).

    Walls at y = 0 and y = L (m), fluid at rest at t = 0 (s), driven from t = 0 by the body
    acceleration F (m/s^2) along x; kinematic viscosity nu (m^2/s). Velocity (m/s):

        u(y, t) = F / (2 nu) y (L - y)
                  - sum_{k odd} 4 F L^2 / (nu pi^3 k^3) sin(k pi y / L) exp(-k^2 pi^2 nu t / L^2)

    Steady state u_max = F L^2 / (8 nu) at y = L / 2. The series is summed until its terms
    are below 1e-16 of u_max (at most 100 000 odd terms: at t = 0 the truncation error is
    then about 1e-11 u_max). Vectorised in y.
    """
    if t < 0.0:
        raise ValueError(f"t = {t!r} s must be >= 0")
    y = np.asarray(y, dtype=np.float64)
    s = math.pi**2 * nu * t / L**2
    steady = F / (2.0 * nu) * y * (L - y)
    total = np.zeros_like(y)
    terms = _series_terms(s)
    for start in range(0, terms, _SERIES_CHUNK):
        k = 2.0 * np.arange(start, min(terms, start + _SERIES_CHUNK)) + 1.0
        amp = 4.0 * F * L**2 / (nu * math.pi**3 * k**3) * np.exp(-np.minimum(k**2 * s, 700.0))
        total += np.sin(np.multiply.outer(y, k) * (math.pi / L)) @ amp
    return steady - total


def couette_newtonian_transient(y: np.ndarray, t: float, u0: float, nu: float,
                                L: float) -> np.ndarray:
    """Start-up plane Couette flow of a Newtonian fluid (Morris, Fox & Zhu 1997, JCP 136).

    Fluid at rest between walls y = 0 and y = L (m); at t = 0 (s) the wall y = L starts to move
    at u0 (m/s); kinematic viscosity nu (m^2/s). Velocity (m/s):

        u(y, t) = u0 y / L
                  + sum_{k>=1} 2 u0 (-1)^k / (k pi) sin(k pi y / L) exp(-k^2 pi^2 nu t / L^2)

    (the Fourier solution of u_t = nu u_yy with these conditions; it tends to u0 y / L). The
    series is summed until its terms are below 1e-16 u0 (at most 100 000 terms; at t = 0 it
    converges only like 1/k, so the t = 0 value is accurate to ~1e-5 u0 away from y = L).
    """
    if t < 0.0:
        raise ValueError(f"t = {t!r} s must be >= 0")
    y = np.asarray(y, dtype=np.float64)
    s = math.pi**2 * nu * t / L**2
    total = np.zeros_like(y)
    terms = _series_terms(s)
    for start in range(0, terms, _SERIES_CHUNK):
        k = np.arange(start, min(terms, start + _SERIES_CHUNK)) + 1.0
        sign = np.where(k % 2.0 == 0.0, 1.0, -1.0)
        amp = 2.0 * u0 * sign / (k * math.pi) * np.exp(-np.minimum(k**2 * s, 700.0))
        total += np.sin(np.multiply.outer(y, k) * (math.pi / L)) @ amp
    return u0 * y / L + total


def power_law_channel(y: np.ndarray, G: float, K: float, n: float,
                      half_width: float) -> np.ndarray:
    """Steady power-law (tau = K g^n) plane channel flow, centreline y = 0, walls at +-h.

    G: driving force per unit volume (Pa/m, > 0), K: consistency (Pa s^n), n: flow index,
    h = half_width (m). Velocity (m/s):

        u(y) = n / (n + 1) (G / K)^(1/n) (h^((n+1)/n) - |y|^((n+1)/n))

    (tau(y) = G |y| integrated once; n = 1 gives G (h^2 - y^2) / (2 K)).
    """
    y = np.abs(np.asarray(y, dtype=np.float64))
    e = (n + 1.0) / n
    return n / (n + 1.0) * (G / K) ** (1.0 / n) * (half_width**e - np.minimum(y, half_width)**e)


def bingham_channel(y: np.ndarray, G: float, tau_y: float, mu_p: float,
                    half_width: float) -> np.ndarray:
    """Steady ideal-Bingham plane channel flow (plug flow), centreline y = 0, walls at +-h.

    G: driving force per unit volume (Pa/m, > 0), tau_y: yield stress (Pa), mu_p: plastic
    viscosity (Pa s), h = half_width (m). The plug half-width is y0 = tau_y / G; there is no
    flow when tau_y >= G h. Velocity (m/s):

        y0 <= |y| <= h:  u = G / (2 mu_p) (h^2 - y^2) - tau_y / mu_p (h - |y|)
        |y| <= y0:       u = (G h - tau_y)^2 / (2 mu_p G)

    (e.g. the Basilisk test "Poiseuille flow of a yield-stress fluid").
    """
    y = np.minimum(np.abs(np.asarray(y, dtype=np.float64)), half_width)
    if tau_y >= G * half_width:
        return np.zeros_like(y)
    y0 = tau_y / G
    sheared = G / (2.0 * mu_p) * (half_width**2 - y**2) - tau_y / mu_p * (half_width - y)
    plug = (G * half_width - tau_y) ** 2 / (2.0 * mu_p * G)
    return np.where(y <= y0, plug, sheared)


def hydrostatic_pressure(y: np.ndarray, rho: float, g: float, H: float) -> np.ndarray:
    """Hydrostatic gauge pressure p = rho g (H - y) (Pa) below a free surface at y = H (m).

    rho: density (kg/m^3), g: gravitational acceleration magnitude (m/s^2); p = 0 at and above
    the surface.
    """
    y = np.asarray(y, dtype=np.float64)
    return rho * g * np.maximum(H - y, 0.0)


def hydrostatic_pressure_tait(y: np.ndarray, rho0: float, g: float, H: float, c0: float,
                              gamma: float = 7.0) -> np.ndarray:
    """Gauge pressure (Pa) of a weakly-compressible column at rest under the Tait equation
    p = B ((rho / rho0)^gamma - 1), B = rho0 c0^2 / gamma: the weight above each point,
    dp/dy = -g rho(p), with the bottom (y = 0) carrying the whole column, p(0) = rho0 g H.

    H (m) is the depth the column would have at rho0 (its mass per unit width over rho0);
    compressed, its surface lies below H by about g H^2 / (2 c0^2). With s = 1 + p / B the
    balance integrates in closed form, s^k = s_0^k - k g rho0 y / B, k = (gamma - 1) / gamma.
    rho0: rest density (kg/m^3), g: gravity magnitude (m/s^2), c0: sound speed (m/s), y in m
    from the bottom; p = 0 at and above the compressed surface. As c0 -> infinity this is
    :func:`hydrostatic_pressure`; at c0 = 10 sqrt(2 g H) it lies below rho0 g (H - y) by up
    to 0.25 % of rho0 g H (at the surface).
    """
    y = np.asarray(y, dtype=np.float64)
    B = rho0 * c0**2 / gamma
    k = (gamma - 1.0) / gamma
    sk = (1.0 + rho0 * g * H / B) ** k - k * g * rho0 * y / B
    return B * (np.maximum(sk, 1.0) ** (1.0 / k) - 1.0)


def taylor_green_kinetic_energy(t: np.ndarray | float, Re: float) -> np.ndarray:
    """Mean kinetic energy per unit mass (m^2/s^2) of the 2-D Taylor-Green vortex.

    Periodic unit square, U = L = 1, u = -U e^{bt} cos(2 pi x) sin(2 pi y),
    v = U e^{bt} sin(2 pi x) cos(2 pi y), b = -8 pi^2 / Re:
    (1/2) <u^2 + v^2> = 0.25 exp(-16 pi^2 t / Re) (t in s; Taylor & Green 1937).
    """
    t = np.asarray(t, dtype=np.float64)
    return 0.25 * np.exp(-16.0 * math.pi**2 * t / Re)


def ritter_depth(x: np.ndarray, t: float, h0: float, g: float) -> np.ndarray:
    """Water depth (m) of Ritter's (1892) dam break over a dry, frictionless bed.

    Reservoir of depth h0 (m) for x < 0 (m), dry bed for x > 0, dam removed at t = 0 (s);
    g in m/s^2, c0 = sqrt(g h0):

        h = h0                        for x <= -c0 t
        h = (2 c0 - x / t)^2 / (9 g)  for -c0 t <= x <= 2 c0 t
        h = 0                         for x > 2 c0 t

    At the dam site h = 4 h0 / 9; the front is at x = 2 c0 t. t = 0 gives the initial step.
    """
    if t < 0.0:
        raise ValueError(f"t = {t!r} s must be >= 0")
    x = np.asarray(x, dtype=np.float64)
    if t == 0.0:
        return np.where(x <= 0.0, h0, 0.0)
    c0 = math.sqrt(g * h0)
    fan = (2.0 * c0 - x / t) ** 2 / (9.0 * g)
    return np.where(x <= -c0 * t, h0, np.where(x <= 2.0 * c0 * t, fan, 0.0))


__all__ = ["bingham_channel", "channel_flow", "couette_newtonian_transient",
           "hydrostatic_pressure", "hydrostatic_pressure_tait", "poiseuille_newtonian_transient",
           "power_law_channel", "ritter_depth", "shear_rate_from_stress",
           "taylor_green_kinetic_energy"]

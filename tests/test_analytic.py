"""sphkit.reference.analytic: the general channel-flow solver against closed forms,
and the closed forms
against their defining equations.

Tolerances, and why they are what they are:

* Newtonian and power-law channels: the solver inverts tau = mu(g) g by bisection to double
  precision and integrates g with composite 8-point Gauss-Legendre (exact for the linear g of a
  Newtonian fluid; for g ~ y^2 or y^(2/3) the graded centreline interval keeps the error at
  round-off). The observed error is ~1e-14 of u_max, so 1e-12 leaves a margin of 100 and still
  catches any formula or quadrature mistake (those show up at 1e-6 or worse). The power-law
  floor/cap (1e-12 / 1e12 Pa s) only act where g < 1e-24 1/s, far below round-off.
* Bingham (Papanastasiou, m = 1e5 s): away from the plug edge the regularised stress differs
  from the ideal one by tau_y exp(-m g), i.e. exp(-m G delta / mu_p) = e^-1000 at delta =
  0.01 m, so the sheared region must match to round-off (1e-12). Inside the plug the
  regularised fluid creeps with g ~ -ln(1 - G y / tau_y) / m, which adds y0 / m to the plug
  velocity (y0 = tau_y / G): the test checks that bound, and that the error falls like 1/m.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from sphkit.engine.registry import get_registry
from sphkit.reference.analytic import (
    bingham_channel,
    channel_flow,
    couette_newtonian_transient,
    hydrostatic_pressure,
    poiseuille_newtonian_transient,
    power_law_channel,
    ritter_depth,
    shear_rate_from_stress,
    taylor_green_kinetic_energy,
)
from sphkit_plugins.rheology.bingham import Bingham
from sphkit_plugins.rheology.carreau_yasuda import CarreauYasuda
from sphkit_plugins.rheology.herschel_bulkley import HerschelBulkley
from sphkit_plugins.rheology.newtonian import Newtonian
from sphkit_plugins.rheology.power_law import PowerLaw

WIDE = {"mu_min": 1e-12, "mu_max": 1e12}


# -- steady channel: general solver vs closed forms --------------------------------------------
def test_channel_newtonian_is_parabola():
    mu, G, h = 2.0, 3.0, 0.5
    y, u = channel_flow(Newtonian, {"mu": mu}, G, h)
    assert y.shape == u.shape == (2001,)
    assert y[0] == -h and y[-1] == h
    exact = G / (2.0 * mu) * (h**2 - y**2)
    np.testing.assert_allclose(u, exact, rtol=0.0, atol=1e-12 * exact.max())
    assert u[0] == 0.0 and u[-1] == 0.0


@pytest.mark.parametrize("n", [0.5, 1.0, 1.5])
def test_channel_power_law_matches_closed_form(n):
    K, G, h = 0.7, 2.0, 1.0
    y, u = channel_flow(PowerLaw, {"K": K, "n": n, **WIDE}, G, h)
    exact = power_law_channel(y, G, K, n, h)
    np.testing.assert_allclose(u, exact, rtol=0.0, atol=1e-12 * exact.max())


def test_power_law_closed_form_n1_is_newtonian():
    y = np.linspace(-1.0, 1.0, 11)
    np.testing.assert_allclose(power_law_channel(y, 2.0, 0.5, 1.0, 1.0),
                               2.0 / (2.0 * 0.5) * (1.0 - y**2), rtol=1e-14)


def test_channel_herschel_bulkley_without_yield_is_power_law():
    K, n, G, h = 1.3, 0.5, 1.0, 0.5
    params = {"tau_y": 0.0, "K": K, "n": n, "m": 1.0, "mu_max": 1e12}
    y, u = channel_flow(HerschelBulkley, params, G, h)
    exact = power_law_channel(y, G, K, n, h)
    np.testing.assert_allclose(u, exact, rtol=0.0, atol=1e-12 * exact.max())


def test_channel_d_norm_convention_is_a_rescaled_consistency():
    # with shear_rate = "D_norm", mu = K (g / sqrt 2)^(n-1) = K' g^(n-1), K' = K 2^((1-n)/2)
    K, n, G, h = 1.0, 0.5, 1.0, 1.0
    y, u = channel_flow(PowerLaw, {"K": K, "n": n, **WIDE, "shear_rate": "D_norm"}, G, h)
    exact = power_law_channel(y, G, K * 2.0 ** ((1.0 - n) / 2.0), n, h)
    np.testing.assert_allclose(u, exact, rtol=0.0, atol=1e-12 * exact.max())


BINGHAM = {"mu_p": 1.0, "tau_y": 0.2, "G": 1.0, "h": 0.5}  # Basilisk's yield-stress case


def _bingham(m):
    p = {"mu_p": BINGHAM["mu_p"], "tau_y": BINGHAM["tau_y"], "m": m}
    y, u = channel_flow(Bingham, p, BINGHAM["G"], BINGHAM["h"])
    exact = bingham_channel(y, BINGHAM["G"], BINGHAM["tau_y"], BINGHAM["mu_p"], BINGHAM["h"])
    return y, u, exact


def test_channel_bingham_papanastasiou_matches_plug_flow_away_from_edge():
    m = 1e5
    y, u, exact = _bingham(m)
    y0 = BINGHAM["tau_y"] / BINGHAM["G"]
    sheared = np.abs(y) >= y0 + 0.01
    np.testing.assert_allclose(u[sheared], exact[sheared], rtol=0.0,
                               atol=1e-12 * exact.max())
    plug = np.abs(y) <= y0 - 0.01
    err = u[plug] - exact[plug]
    assert np.all(err >= 0.0)  # the regularised plug creeps: it is never slower
    assert np.all(err <= 1.05 * y0 / m)  # the creep bound y0 / m derived in the module doc


def test_channel_bingham_plug_error_falls_like_one_over_m():
    errs = []
    for m in (1e3, 1e4, 1e5):
        y, u, exact = _bingham(m)
        errs.append(abs(u[y.size // 2] - exact[y.size // 2]))
    assert errs[0] / errs[1] == pytest.approx(10.0, rel=0.02)
    assert errs[1] / errs[2] == pytest.approx(10.0, rel=0.02)


def test_bingham_closed_form_properties():
    G, tau_y, mu_p, h = 1.0, 0.2, 1.0, 0.5
    y = np.linspace(-h, h, 1001)
    u = bingham_channel(y, G, tau_y, mu_p, h)
    assert u[0] == pytest.approx(0.0, abs=1e-15) and u[-1] == pytest.approx(0.0, abs=1e-15)
    assert u.max() == pytest.approx((G * h - tau_y) ** 2 / (2 * mu_p * G), rel=1e-14)
    # continuous at the plug edge, and tau_y = 0 is the Newtonian parabola
    y0 = tau_y / G
    edge = bingham_channel(np.array([y0 - 1e-12, y0 + 1e-12]), G, tau_y, mu_p, h)
    assert edge[0] == pytest.approx(edge[1], abs=1e-12)
    np.testing.assert_allclose(bingham_channel(y, G, 0.0, mu_p, h),
                               G / (2 * mu_p) * (h**2 - y**2), rtol=1e-13, atol=1e-16)
    assert not bingham_channel(y, G, G * h, mu_p, h).any()  # yield stress holds the fluid


def test_channel_carreau_yasuda_against_independent_quadrature():
    # an independent route: brentq for each stress, adaptive quad for the integral
    p = CarreauYasuda.Options.model_validate(CarreauYasuda.example_params)
    G, h = 2000.0, 0.05
    y, u = channel_flow(CarreauYasuda, p, G, h, n=201)

    def rate(s):
        tau = G * s
        if tau == 0.0:
            return 0.0
        return brentq(lambda g: float(CarreauYasuda.viscosity(np.array([g]), p)[0]) * g - tau,
                      0.0, tau / p.mu_inf + 1.0, xtol=1e-300, rtol=1e-15)

    for yi in (0.0, 0.01, 0.03, 0.049):
        ref, _ = quad(rate, yi, h, epsabs=0.0, epsrel=1e-13)
        got = np.interp(yi, y, u) if yi not in y else u[np.searchsorted(y, yi)]
        assert got == pytest.approx(ref, rel=1e-10)


def test_channel_carreau_yasuda_n1_is_newtonian_mu0():
    p = {**CarreauYasuda.example_params, "n": 1.0}
    y, u = channel_flow(CarreauYasuda, p, 10.0, 0.1)
    exact = 10.0 / (2.0 * 135.0) * (0.1**2 - y**2)
    np.testing.assert_allclose(u, exact, rtol=0.0, atol=1e-12 * exact.max())


def test_channel_flow_sign_zero_and_arguments():
    y, u = channel_flow(Newtonian, {"mu": 1.0}, -1.0, 1.0, n=5)
    np.testing.assert_allclose(u, -(1.0 - y**2) / 2.0, rtol=1e-13, atol=1e-16)
    _, u0 = channel_flow(Newtonian, {"mu": 1.0}, 0.0, 1.0, n=5)
    assert not u0.any()
    y2, _ = channel_flow(Newtonian, {"mu": 1.0}, 1.0, 1.0, n=4)  # even n: no centre point
    assert y2.size == 4
    with pytest.raises(ValueError, match="half_width"):
        channel_flow(Newtonian, {"mu": 1.0}, 1.0, 0.0)
    with pytest.raises(ValueError, match="n = 1"):
        channel_flow(Newtonian, {"mu": 1.0}, 1.0, 1.0, n=1)


def test_shear_rate_from_stress_inverts_the_law():
    p = Bingham.Options(mu_p=1.0, tau_y=10.0, m=1e4)
    tau = np.array([0.0, 1e-9, 1e-3, 5.0, 9.999, 10.0, 11.0, 1e6])
    g = shear_rate_from_stress(Bingham, p, tau)
    assert g[0] == 0.0 and np.all(g[1:] > 0.0)
    np.testing.assert_allclose(Bingham.viscosity(g, p) * g, tau, rtol=1e-13)


REGISTERED = [(n, get_registry().get("rheology", n)) for n in get_registry().names("rheology")]


@pytest.mark.parametrize(("name", "cls"), REGISTERED, ids=[n for n, _ in REGISTERED])
def test_channel_flow_works_for_every_registered_rheology(name, cls):
    y, u = channel_flow(cls, cls.example_params, 1e3, 0.1)
    assert np.all(np.isfinite(u))
    assert u[0] == 0.0 and u[-1] == 0.0
    np.testing.assert_allclose(u, u[::-1], rtol=1e-13, atol=0.0)  # symmetric
    centre = y.size // 2
    assert np.all(np.diff(u[centre:]) <= 0.0) and u[centre] > 0.0  # fastest at the centreline


# -- transient Newtonian series ------------------------------------------------------------------
MORRIS = {"F": 2e-4, "nu": 1e-6, "L": 1e-3}  # the commonly quoted Morris et al. (1997) set


def _umax():
    return MORRIS["F"] * MORRIS["L"] ** 2 / (8.0 * MORRIS["nu"])


def test_poiseuille_transient_starts_at_rest():
    y = np.linspace(0.0, MORRIS["L"], 201)
    u = poiseuille_newtonian_transient(y, 0.0, **MORRIS)
    np.testing.assert_allclose(u, 0.0, atol=1e-10 * _umax())


def test_poiseuille_transient_reaches_the_steady_parabola():
    y = np.linspace(0.0, MORRIS["L"], 201)
    late = 5.0 * MORRIS["L"] ** 2 / MORRIS["nu"]  # slowest mode decayed by exp(-5 pi^2)
    u = poiseuille_newtonian_transient(y, late, **MORRIS)
    steady = MORRIS["F"] / (2 * MORRIS["nu"]) * y * (MORRIS["L"] - y)
    np.testing.assert_allclose(u, steady, rtol=0.0, atol=1e-14 * _umax())
    assert u.max() == pytest.approx(_umax(), rel=1e-12)


def test_poiseuille_transient_solves_the_diffusion_equation():
    # u_t = nu u_yy + F with u = 0 at both walls, by central differences (residual ~1e-7 F)
    F, nu, L, t = 1.0, 1.0, 1.0, 0.05
    dy, dt = 1e-3, 1e-6
    y = np.linspace(0.1, 0.9, 9)
    u_t = (poiseuille_newtonian_transient(y, t + dt, F, nu, L)
           - poiseuille_newtonian_transient(y, t - dt, F, nu, L)) / (2 * dt)
    u_yy = (poiseuille_newtonian_transient(y + dy, t, F, nu, L)
            - 2 * poiseuille_newtonian_transient(y, t, F, nu, L)
            + poiseuille_newtonian_transient(y - dy, t, F, nu, L)) / dy**2
    np.testing.assert_allclose(u_t, nu * u_yy + F, rtol=0.0, atol=1e-5 * F)
    walls = poiseuille_newtonian_transient(np.array([0.0, L]), t, F, nu, L)
    np.testing.assert_allclose(walls, 0.0, atol=1e-15)


def test_couette_transient_limits_and_equation():
    u0, nu, L = 2.5e-5, 1e-6, 1e-3
    y = np.linspace(0.0, L, 101)
    late = couette_newtonian_transient(y, 5.0 * L**2 / nu, u0, nu, L)
    np.testing.assert_allclose(late, u0 * y / L, rtol=0.0, atol=1e-14 * u0)
    start = couette_newtonian_transient(y[y <= 0.9 * L], 0.0, u0, nu, L)
    np.testing.assert_allclose(start, 0.0, atol=1e-4 * u0)  # 1/k series: slow at t = 0
    t, dy, dt = 0.05 * L**2 / nu, 1e-3 * L, 1e-6 * L**2 / nu
    yi = np.linspace(0.1, 0.9, 9) * L
    u_t = (couette_newtonian_transient(yi, t + dt, u0, nu, L)
           - couette_newtonian_transient(yi, t - dt, u0, nu, L)) / (2 * dt)
    u_yy = (couette_newtonian_transient(yi + dy, t, u0, nu, L)
            - 2 * couette_newtonian_transient(yi, t, u0, nu, L)
            + couette_newtonian_transient(yi - dy, t, u0, nu, L)) / dy**2
    scale = u0 * nu / L**2
    np.testing.assert_allclose(u_t, nu * u_yy, rtol=0.0, atol=1e-5 * scale)
    walls = couette_newtonian_transient(np.array([0.0, L]), t, u0, nu, L)
    np.testing.assert_allclose(walls, [0.0, u0], atol=1e-15 * u0 + 1e-20)


def test_transient_series_reject_negative_time():
    with pytest.raises(ValueError, match="t ="):
        poiseuille_newtonian_transient(np.zeros(2), -1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="t ="):
        couette_newtonian_transient(np.zeros(2), -1.0, 1.0, 1.0, 1.0)


# -- other closed forms -------------------------------------------------------------------------
def test_hydrostatic_pressure():
    y = np.array([0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(hydrostatic_pressure(y, 1000.0, 9.81, 1.0),
                               [9810.0, 4905.0, 0.0, 0.0])


def test_taylor_green_energy_matches_the_velocity_field():
    Re, t = 100.0, 0.3
    b = -8.0 * math.pi**2 / Re
    x = (np.arange(64) + 0.5) / 64
    X, Y = np.meshgrid(x, x)
    u = -math.exp(b * t) * np.cos(2 * np.pi * X) * np.sin(2 * np.pi * Y)
    v = math.exp(b * t) * np.sin(2 * np.pi * X) * np.cos(2 * np.pi * Y)
    assert float(taylor_green_kinetic_energy(t, Re)) == pytest.approx(
        0.5 * np.mean(u**2 + v**2), rel=1e-12)
    assert float(taylor_green_kinetic_energy(0.0, Re)) == 0.25


def test_ritter_dam_break():
    h0, g, t = 0.3, 9.81, 0.4
    c0 = math.sqrt(g * h0)
    assert float(ritter_depth(0.0, t, h0, g)) == pytest.approx(4.0 * h0 / 9.0, rel=1e-14)
    assert float(ritter_depth(-c0 * t, t, h0, g)) == pytest.approx(h0, rel=1e-14)
    assert float(ritter_depth(-2.0 * c0 * t, t, h0, g)) == h0
    assert float(ritter_depth(2.0 * c0 * t * (1 + 1e-12), t, h0, g)) == 0.0
    # mass: the fan holds what left the reservoir stretch [-c0 t, 0]
    fan, _ = quad(lambda x: float(ritter_depth(x, t, h0, g)), -c0 * t, 2 * c0 * t,
                  epsabs=0.0, epsrel=1e-12)
    assert fan == pytest.approx(h0 * c0 * t, rel=1e-10)
    np.testing.assert_array_equal(ritter_depth(np.array([-1.0, 0.0, 1.0]), 0.0, h0, g),
                                  [h0, h0, 0.0])

"""Herschel-Bulkley: conformance kit, limits, the cap, extremes, bad input."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from sphkit.testing import rheology_checks, strict_call
from sphkit_plugins.rheology.herschel_bulkley import HerschelBulkley

BASE = {"tau_y": 100.0, "K": 10.0, "n": 0.5, "m": 1000.0}
EXTREMES = {
    "n0.2": {**BASE, "n": 0.2},
    "n1.5": {**BASE, "n": 1.5},
    "no_yield_thinning": {**BASE, "tau_y": 0.0, "n": 0.3},
    "no_yield_thickening": {**BASE, "tau_y": 0.0, "n": 1.5},
    "d_norm": {**BASE, "shear_rate": "D_norm"},
}


def _params(**values):
    return HerschelBulkley.Options.model_validate({**BASE, **values})


@pytest.mark.parametrize("check", rheology_checks(HerschelBulkley))
def test_conformance(check):
    check()


@pytest.mark.parametrize(
    "check",
    [c for label, ex in EXTREMES.items()
     for c in rheology_checks(HerschelBulkley, example=ex, label=f"herschel_bulkley_{label}")])
def test_conformance_at_extremes(check):
    check()


def test_hand_value():
    g = 4.0  # K g^(n-1) = 10 / 2 = 5; yield term 100 (1 - e^-4000) / 4 = 25
    assert float(HerschelBulkley.viscosity(np.array([g]), _params())[0]) == pytest.approx(
        5.0 + 25.0, rel=1e-14)


def test_newtonian_and_bingham_limits():
    g = np.logspace(-6, 6, 25)
    newt = HerschelBulkley.viscosity(g, _params(tau_y=0.0, n=1.0))
    np.testing.assert_array_equal(newt, 10.0)
    bing = HerschelBulkley.viscosity(g, _params(n=1.0))
    np.testing.assert_allclose(bing, 10.0 + 100.0 * -np.expm1(-1000.0 * g) / g, rtol=1e-14)


def test_cap_holds_at_rest_for_shear_thinning():
    p = _params(mu_max=5e4)
    mu = strict_call(HerschelBulkley.viscosity, np.array([0.0, 1e-12, 1e-6]), p)
    np.testing.assert_array_equal(mu, 5e4)
    assert HerschelBulkley.max_viscosity(p) == 5e4


def test_stress_approaches_tau_y():
    # tau = K g^n + tau_y (1 - exp(-m g)) -> tau_y as g -> 0 with m g >> 1
    p = _params(m=1e6, mu_max=1e9)  # the cap would act below g = 1e-4
    g = np.logspace(-4, -2, 5)
    tau = HerschelBulkley.viscosity(g, p) * g
    np.testing.assert_allclose(tau, 100.0 + 10.0 * np.sqrt(g), rtol=1e-14)


@pytest.mark.parametrize("n", [0.2, 1.5])
def test_extremes_finite(n):
    g = np.concatenate([[0.0], np.logspace(-12, 12, 300)])
    mu = strict_call(HerschelBulkley.viscosity, g, _params(n=n))
    assert np.all(np.isfinite(mu)) and np.all(mu > 0)
    assert np.all(mu <= 1e6)
    if n < 1:
        assert np.all(np.diff(mu) <= 1e-12 * mu[1:])


def test_d_norm_is_gamma_dot_over_sqrt2():
    g = np.array([0.0, 1e-3, 2.0, 1e5])
    np.testing.assert_allclose(HerschelBulkley.viscosity(g, _params(shear_rate="D_norm")),
                               HerschelBulkley.viscosity(g / math.sqrt(2.0), _params()),
                               rtol=1e-15)


@pytest.mark.parametrize(("bad", "field"), [
    ({"tau_y": -1.0}, "tau_y"), ({"K": 0.0}, "K"), ({"n": -0.5}, "n"), ({"m": 0.0}, "m"),
    ({"mu_max": -1.0}, "mu_max"), ({"K": float("inf")}, "K"),
])
def test_bad_parameter_names_the_field(bad, field):
    with pytest.raises(ValidationError) as info:
        _params(**bad)
    assert field in {str(p) for e in info.value.errors() for p in e["loc"]}


def test_missing_m_is_reported():
    with pytest.raises(ValidationError, match="m"):
        HerschelBulkley.Options.model_validate({"tau_y": 1.0, "K": 1.0, "n": 0.5})

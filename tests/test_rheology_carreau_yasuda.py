"""Carreau-Yasuda: conformance kit, the reference paper's parameters, extremes, bad input."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from sphkit.testing import rheology_checks, strict_call
from sphkit_plugins.rheology.carreau_yasuda import CarreauYasuda

PAPER = {"mu_0": 135.0, "mu_inf": 5.0, "lambda": 0.036, "n": 0.9}  # the reference sand
EXTREMES = {
    "ratio1e6_n0.2": {"mu_0": 1e6, "mu_inf": 1.0, "lambda": 10.0, "n": 0.2},
    "ratio1e6_n1.5": {"mu_0": 1e6, "mu_inf": 1.0, "lambda": 10.0, "n": 1.5},
    "yasuda_a0.5_d_norm": {**PAPER, "a": 0.5, "shear_rate": "D_norm"},
    "mu_inf_zero": {"mu_0": 10.0, "mu_inf": 0.0, "lambda": 1.0, "n": 0.3},
}


def _params(**values):
    return CarreauYasuda.Options.model_validate({**PAPER, **values})


@pytest.mark.parametrize("check", rheology_checks(CarreauYasuda))
def test_conformance(check):
    check()


@pytest.mark.parametrize(
    "check",
    [c for label, ex in EXTREMES.items()
     for c in rheology_checks(CarreauYasuda, example=ex, label=f"carreau_yasuda_{label}")])
def test_conformance_at_extremes(check):
    check()


def test_paper_parameters_by_hand():
    # g = 10 1/s: (lambda g)^2 = 0.1296, [1.1296]^(-0.05) = 0.99392...; mu = 5 + 130 * that
    p = _params()
    by_hand = 5.0 + 130.0 * math.exp(-0.05 * math.log(1.0 + (0.036 * 10.0) ** 2))
    mu = float(CarreauYasuda.viscosity(np.array([10.0]), p)[0])
    assert mu == pytest.approx(by_hand, rel=1e-14)
    assert mu == pytest.approx(134.2103, abs=1e-4)


def test_d_norm_is_gamma_dot_over_sqrt2():
    g = np.array([0.0, 0.1, 1.0, 27.7, 1e3, 1e8])
    d = CarreauYasuda.viscosity(g, _params(shear_rate="D_norm"))
    e = CarreauYasuda.viscosity(g / math.sqrt(2.0), _params())
    np.testing.assert_allclose(d, e, rtol=1e-15)
    assert d[2] > e[2] * (1 - 1e-15)  # thinning: a smaller rate is more viscous
    assert d[2] != CarreauYasuda.viscosity(g, _params())[2]


@pytest.mark.parametrize("n", [0.2, 1.5])
def test_extreme_ratio_finite_and_monotone(n):
    p = _params(mu_0=1e6, mu_inf=1.0, n=n, **{"lambda": 10.0})
    g = np.concatenate([[0.0], np.logspace(-12, 12, 500)])
    mu = strict_call(CarreauYasuda.viscosity, g, p)
    assert np.all(np.isfinite(mu)) and np.all(mu > 0)
    step = np.diff(mu)
    assert np.all(step <= 1e-12 * mu[1:]) if n < 1 else np.all(step >= -1e-12 * mu[1:])
    assert mu[0] == pytest.approx(1e6, rel=1e-14)
    if n < 1:
        # (lambda g)^(n-1) = (1e13)^-0.8 = 4e-11, times mu_0 / mu_inf = 1e6
        assert mu[-1] == pytest.approx(1.0, rel=1e-4)


def test_max_viscosity():
    assert CarreauYasuda.max_viscosity(_params()) == 135.0
    assert CarreauYasuda.max_viscosity(_params(n=1.5)) == math.inf


def test_config_key_is_lambda():
    p = _params()
    assert p.lambda_ == 0.036
    assert p.model_dump()["lambda"] == 0.036  # dumps as a config writes it
    assert CarreauYasuda.Options.model_validate(p.model_dump()) == p
    assert CarreauYasuda.Options(mu_0=1.0, mu_inf=0.0, lambda_=1.0, n=0.5).lambda_ == 1.0


@pytest.mark.parametrize(("bad", "field"), [
    ({"mu_0": -1.0}, "mu_0"),
    ({"mu_inf": -1.0}, "mu_inf"),
    ({"lambda": -0.1}, "lambda"),
    ({"n": 0.0}, "n"),
    ({"a": float("nan")}, "a"),
    ({"shear_rate": "D"}, "shear_rate"),
])
def test_bad_parameter_names_the_field(bad, field):
    with pytest.raises(ValidationError) as info:
        _params(**bad)
    assert field in {str(p) for e in info.value.errors() for p in e["loc"]}


def test_mu_inf_above_mu_0_is_rejected_with_both_values():
    with pytest.raises(ValidationError, match=r"mu_inf \(200.0 Pa s\).*mu_0 \(135.0 Pa s\)"):
        _params(mu_inf=200.0)


def test_unknown_key_is_rejected():
    with pytest.raises(ValidationError, match="lamda"):
        _params(lamda=0.03)

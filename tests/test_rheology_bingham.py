"""Bingham (Papanastasiou and bi-viscosity): conformance kit, the yield-stress physics,
the regularisation options and bad input."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from sphkit.testing import rheology_checks, strict_call
from sphkit_plugins.rheology.bingham import Bingham

PAPA = {"mu_p": 1.0, "tau_y": 1000.0, "regularisation": "papanastasiou", "m": 100.0}
BIVISC_MU = {"mu_p": 1.0, "tau_y": 1000.0, "regularisation": "bi_viscosity", "mu_max": 1e5}
BIVISC_GC = {"mu_p": 1.0, "tau_y": 1000.0, "regularisation": "bi_viscosity", "gamma_c": 0.05}
EXAMPLES = {
    "bi_viscosity_mu_max": BIVISC_MU,
    "bi_viscosity_gamma_c": BIVISC_GC,
    "papanastasiou_large_m": {**PAPA, "m": 1e6},
    "papanastasiou_d_norm": {**PAPA, "shear_rate": "D_norm"},
}


def _params(base=PAPA, **values):
    return Bingham.Options.model_validate({**base, **values})


@pytest.mark.parametrize("check", rheology_checks(Bingham))
def test_conformance(check):
    check()


@pytest.mark.parametrize(
    "check",
    [c for label, ex in EXAMPLES.items()
     for c in rheology_checks(Bingham, example=ex, label=f"bingham_{label}")])
def test_conformance_other_regularisations(check):
    check()


def test_papanastasiou_hand_value():
    p = _params()
    g = 0.02  # m g = 2
    by_hand = 1.0 + 1000.0 * (1.0 - math.exp(-2.0)) / 0.02
    assert float(Bingham.viscosity(np.array([g]), p)[0]) == pytest.approx(by_hand, rel=1e-14)
    assert float(Bingham.viscosity(np.array([0.0]), p)[0]) == 1.0 + 1000.0 * 100.0


def test_papanastasiou_small_rate_series():
    # (1 - e^{-z}) / z = 1 - z/2 + z^2/6 - ..., no cancellation at tiny m g
    p = _params()
    g = np.array([1e-14, 1e-10, 1e-6])
    z = 100.0 * g
    series = 1 - z / 2 + z**2 / 6 - z**3 / 24
    np.testing.assert_allclose(Bingham.viscosity(g, p), 1.0 + 1e5 * series, rtol=1e-14)


def test_stress_approaches_tau_y_for_large_m():
    # tau = mu g = mu_p g + tau_y (1 - exp(-m g)) -> tau_y + mu_p g once m g >> 1
    p = _params(m=1e6)
    g = np.logspace(-4, -2, 9)  # m g from 100 to 1e4, yet g -> 0
    tau = Bingham.viscosity(g, p) * g
    np.testing.assert_allclose(tau, 1000.0 + g, rtol=1e-15)
    assert abs(tau[0] - 1000.0) <= 2e-4
    # and the larger m, the smaller the rate at which tau is within 1 % of tau_y
    for m in (1e2, 1e4, 1e6):
        gm = 5.0 / m
        t = float(Bingham.viscosity(np.array([gm]), _params(m=m))[0]) * gm
        assert t == pytest.approx(1000.0 * (1 - math.exp(-5.0)) + gm, rel=1e-13)


def test_bi_viscosity_branches_and_continuity():
    p = _params(BIVISC_MU)
    gc = 1000.0 / (1e5 - 1.0)
    assert p.critical_rate == pytest.approx(gc, rel=1e-15)
    g = np.array([0.0, 0.5 * gc, gc * (1 - 1e-12), gc, 2 * gc, 10.0])
    mu = Bingham.viscosity(g, p)
    np.testing.assert_allclose(mu[:3], 1e5)
    np.testing.assert_allclose(mu[3:], 1.0 + 1000.0 / g[3:], rtol=1e-15)
    assert mu[3] == pytest.approx(1e5, rel=1e-12)  # continuous at gamma_c
    q = _params(BIVISC_GC)
    assert q.rest_viscosity == pytest.approx(1.0 + 1000.0 / 0.05, rel=1e-15)
    assert Bingham.max_viscosity(q) == q.rest_viscosity
    assert Bingham.max_viscosity(p) == 1e5


@pytest.mark.parametrize("base", [PAPA, BIVISC_MU, BIVISC_GC])
def test_tau_y_zero_is_newtonian(base):
    p = _params(base, tau_y=0.0)
    g = np.concatenate([[0.0], np.logspace(-12, 12, 49)])
    np.testing.assert_array_equal(strict_call(Bingham.viscosity, g, p), 1.0)


def test_regularisation_field_rules():
    with pytest.raises(ValidationError, match="needs m"):
        _params(m=None)
    with pytest.raises(ValidationError, match="mu_max = 10.0: only used with"):
        _params(mu_max=10.0)
    with pytest.raises(ValidationError, match="m = 100.0: only used with"):
        _params(BIVISC_MU, m=100.0)
    with pytest.raises(ValidationError, match="exactly one of mu_max"):
        _params(BIVISC_MU, gamma_c=0.1)
    with pytest.raises(ValidationError, match="got neither"):
        _params(BIVISC_MU, mu_max=None)
    with pytest.raises(ValidationError, match=r"mu_max \(0.5 Pa s\) must exceed mu_p"):
        _params(BIVISC_MU, mu_max=0.5)
    with pytest.raises(ValidationError, match="regularisation"):
        _params(regularisation="herschel")


@pytest.mark.parametrize(("bad", "field"), [
    ({"mu_p": 0.0}, "mu_p"), ({"tau_y": -1.0}, "tau_y"), ({"m": -3.0}, "m"),
    ({"tau_y": float("nan")}, "tau_y"),
])
def test_bad_parameter_names_the_field(bad, field):
    with pytest.raises(ValidationError) as info:
        _params(**bad)
    assert field in {str(p) for e in info.value.errors() for p in e["loc"]}

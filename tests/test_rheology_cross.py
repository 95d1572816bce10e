"""Cross: conformance kit, hand values, extremes, bad input."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from sphkit.testing import rheology_checks, strict_call
from sphkit_plugins.rheology.cross import Cross

BASE = {"mu_0": 135.0, "mu_inf": 5.0, "K": 0.036, "m": 0.9}
EXTREMES = {
    "ratio1e6_m0.2": {"mu_0": 1e6, "mu_inf": 1.0, "K": 10.0, "m": 0.2},
    "ratio1e6_m1.5": {"mu_0": 1e6, "mu_inf": 1.0, "K": 10.0, "m": 1.5},
    "d_norm": {**BASE, "shear_rate": "D_norm"},
    "mu_inf_zero": {"mu_0": 10.0, "mu_inf": 0.0, "K": 1.0, "m": 2.0},
}


def _params(**values):
    return Cross.Options.model_validate({**BASE, **values})


@pytest.mark.parametrize("check", rheology_checks(Cross))
def test_conformance(check):
    check()


@pytest.mark.parametrize(
    "check",
    [c for label, ex in EXTREMES.items()
     for c in rheology_checks(Cross, example=ex, label=f"cross_{label}")])
def test_conformance_at_extremes(check):
    check()


def test_hand_value():
    # g = 100 1/s: (K g)^m = 3.6^0.9 = 3.1672...; mu = 5 + 130 / (1 + that)
    by_hand = 5.0 + 130.0 / (1.0 + 3.6**0.9)
    mu = float(Cross.viscosity(np.array([100.0]), _params())[0])
    assert mu == pytest.approx(by_hand, rel=1e-14)
    assert mu == pytest.approx(36.1962, abs=1e-4)


def test_half_way_at_rate_one_over_k():
    p = _params(K=0.25, m=1.7)
    mu = float(Cross.viscosity(np.array([4.0]), p)[0])
    assert mu == pytest.approx(70.0, rel=1e-14)


def test_d_norm_is_gamma_dot_over_sqrt2():
    g = np.array([0.0, 0.3, 3.0, 3e4])
    np.testing.assert_allclose(Cross.viscosity(g, _params(shear_rate="D_norm")),
                               Cross.viscosity(g / math.sqrt(2.0), _params()), rtol=1e-15)


@pytest.mark.parametrize("m", [0.2, 1.5])
def test_extreme_ratio_finite_and_monotone(m):
    p = _params(mu_0=1e6, mu_inf=1.0, m=m)
    g = np.concatenate([[0.0], np.logspace(-12, 12, 500)])
    mu = strict_call(Cross.viscosity, g, p)
    assert np.all(np.isfinite(mu)) and np.all(mu > 0)
    assert np.all(np.diff(mu) <= 1e-12 * mu[1:])
    assert mu[0] == pytest.approx(1e6, rel=1e-14)


def test_max_viscosity():
    assert Cross.max_viscosity(_params()) == 135.0


@pytest.mark.parametrize(("bad", "field"), [
    ({"mu_0": -1.0}, "mu_0"), ({"mu_inf": -5.0}, "mu_inf"), ({"K": -1.0}, "K"),
    ({"m": 0.0}, "m"), ({"mu_0": float("inf")}, "mu_0"),
])
def test_bad_parameter_names_the_field(bad, field):
    with pytest.raises(ValidationError) as info:
        _params(**bad)
    assert field in {str(p) for e in info.value.errors() for p in e["loc"]}


def test_mu_inf_above_mu_0_is_rejected():
    with pytest.raises(ValidationError, match=r"mu_inf \(500.0 Pa s\).*mu_0"):
        _params(mu_inf=500.0)

"""Power law: conformance kit, floor and cap, extremes, bad input."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from sphkit.testing import rheology_checks, strict_call
from sphkit_plugins.rheology.power_law import PowerLaw

BASE = {"K": 10.0, "n": 0.5}
EXTREMES = {
    "n0.2": {"K": 10.0, "n": 0.2},
    "n1.5": {"K": 10.0, "n": 1.5},
    "n1": {"K": 10.0, "n": 1.0},
    "narrow_band_d_norm": {"K": 1.0, "n": 0.5, "mu_min": 0.1, "mu_max": 10.0,
                           "shear_rate": "D_norm"},
}


def _params(**values):
    return PowerLaw.Options.model_validate({**BASE, **values})


@pytest.mark.parametrize("check", rheology_checks(PowerLaw))
def test_conformance(check):
    check()


@pytest.mark.parametrize(
    "check",
    [c for label, ex in EXTREMES.items()
     for c in rheology_checks(PowerLaw, example=ex, label=f"power_law_{label}")])
def test_conformance_at_extremes(check):
    check()


def test_hand_value():
    # K g^(n-1) = 10 * 25^-0.5 = 2
    assert float(PowerLaw.viscosity(np.array([25.0]), _params())[0]) == pytest.approx(
        2.0, rel=1e-14)


def test_floor_and_cap():
    p = _params(mu_min=0.5, mu_max=100.0)
    # K g^-1/2 = 100 at g = 0.01 and 0.5 at g = 400
    g = np.array([0.0, 1e-4, 0.01, 1.0, 400.0, 1e6])
    mu = strict_call(PowerLaw.viscosity, g, p)
    np.testing.assert_allclose(mu, [100.0, 100.0, 100.0, 10.0, 0.5, 0.5], rtol=1e-14)
    assert mu.max() == 100.0 and mu.min() == 0.5  # exactly the floor and cap
    assert PowerLaw.max_viscosity(p) == 100.0


def test_n1_is_newtonian():
    g = np.concatenate([[0.0], np.logspace(-12, 12, 25)])
    np.testing.assert_array_equal(PowerLaw.viscosity(g, _params(n=1.0)), 10.0)


@pytest.mark.parametrize("n", [0.2, 1.5])
def test_extremes_finite_and_monotone(n):
    g = np.concatenate([[0.0], np.logspace(-12, 12, 300)])
    mu = strict_call(PowerLaw.viscosity, g, _params(n=n))
    assert np.all(np.isfinite(mu)) and np.all(mu > 0)
    step = np.diff(mu)
    assert np.all(step <= 1e-12 * mu[1:]) if n < 1 else np.all(step >= -1e-12 * mu[1:])


def test_d_norm_is_gamma_dot_over_sqrt2():
    g = np.array([0.0, 1e-3, 2.0, 1e5])
    np.testing.assert_allclose(PowerLaw.viscosity(g, _params(shear_rate="D_norm")),
                               PowerLaw.viscosity(g / math.sqrt(2.0), _params()), rtol=1e-15)


@pytest.mark.parametrize(("bad", "field"), [
    ({"K": -1.0}, "K"), ({"n": 0.0}, "n"), ({"mu_min": 0.0}, "mu_min"),
    ({"mu_max": float("nan")}, "mu_max"),
])
def test_bad_parameter_names_the_field(bad, field):
    with pytest.raises(ValidationError) as info:
        _params(**bad)
    assert field in {str(p) for e in info.value.errors() for p in e["loc"]}


def test_floor_above_cap_is_rejected_with_both_values():
    with pytest.raises(ValidationError, match=r"mu_min \(5.0 Pa s\).*mu_max \(1.0 Pa s\)"):
        _params(mu_min=5.0, mu_max=1.0)

"""Newtonian: conformance kit and its constant viscosity."""

import numpy as np
import pytest
from pydantic import ValidationError

from sphkit.testing import rheology_checks
from sphkit_plugins.rheology.newtonian import Newtonian


@pytest.mark.parametrize("check", rheology_checks(Newtonian))
def test_conformance(check):
    check()


def test_constant_and_rate_independent():
    p = Newtonian.Options(mu=0.01)
    g = np.logspace(-12, 12, 7)
    np.testing.assert_array_equal(Newtonian.viscosity(g, p), 0.01)
    assert Newtonian.constant_viscosity(p) == 0.01
    assert Newtonian.max_viscosity(p) == 0.01
    assert not Newtonian.needs_strain_rate


def test_inviscid_is_allowed_negative_is_not():
    assert Newtonian.Options(mu=0.0).mu == 0.0
    with pytest.raises(ValidationError) as info:
        Newtonian.Options(mu=-1.0)
    assert info.value.errors()[0]["loc"] == ("mu",)

"""Every registered kernel passes the conformance kit; the kit catches broken kernels."""

import math

import pytest

from sphkit.api.plugins import Kernel
from sphkit.engine.registry import get_registry
from sphkit.testing import kernel_checks
from sphkit_plugins.kernels.cubic_spline import CubicSpline
from sphkit_plugins.kernels.wendland_c2 import WendlandC2

_reg = get_registry()
KERNELS = [_reg.get("kernel", n) for n in _reg.names("kernel")]


@pytest.mark.parametrize("check", [c for k in KERNELS for c in kernel_checks(k)])
def test_registered_kernel(check):
    check()


def test_builtin_kernels_are_registered():
    assert {"cubic_spline", "wendland_c2"} <= {k.name for k in KERNELS}


class WrongNormalisation(Kernel):
    """The cubic spline with the 1D-style constant 1/pi instead of 5/(14 pi)."""

    name = "wrong_normalisation"
    description = "broken on purpose"
    citation = "test"
    support = 2.0
    sigma2d = 1.0 / math.pi
    f = CubicSpline.f
    df = CubicSpline.df


class WrongGradient(Kernel):
    """Cubic-spline values with the Wendland derivative: dwdr is not the derivative of w."""

    name = "wrong_gradient"
    description = "broken on purpose"
    citation = "test"
    support = 2.0
    sigma2d = CubicSpline.sigma2d
    f = CubicSpline.f
    df = WendlandC2.df


def _checks(cls):
    return {p.id.split("-", 1)[1]: p.values[0] for p in kernel_checks(cls)}


def test_kit_catches_wrong_normalisation():
    checks = _checks(WrongNormalisation)
    with pytest.raises(AssertionError, match="integral of W"):
        checks.pop("normalisation")()
    for check in checks.values():  # only the normalisation is wrong
        check()


def test_kit_catches_inconsistent_gradient():
    checks = _checks(WrongGradient)
    with pytest.raises(AssertionError, match="central differences"):
        checks["gradient_matches_finite_difference"]()
    checks["normalisation"]()


def test_kernel_check_ids():
    ids = [p.id for p in kernel_checks(CubicSpline)]
    assert "cubic_spline-normalisation" in ids
    assert len(ids) == len(set(ids))

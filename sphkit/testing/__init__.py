"""The conformance kit for plugin authors: named, pytest-parametrizable checks per plugin kind.

One entry point per kind, in the style of scikit-learn's ``parametrize_with_checks``::

    import pytest
    from sphkit.testing import rheology_checks, scheme_checks, scene_checks

    @pytest.mark.parametrize("check", rheology_checks(MyRheology))
    def test_my_rheology(check):
        check()

    @pytest.mark.parametrize("check", scheme_checks(MyScheme))
    def test_my_scheme(check):
        check()

Each item is a ``pytest.param`` wrapping a zero-argument callable that raises
``AssertionError`` with a readable message when the plugin breaks a rule; its id is
``"<plugin name>-<check name>"`` (e.g. ``carreau_yasuda-finite_at_zero``).

========================  ====================================================================
entry point               module
========================  ====================================================================
:func:`kernel_checks`     :mod:`sphkit.testing.kernel`
:func:`rheology_checks`   :mod:`sphkit.testing.rheology` (and :class:`Limit`)
:func:`scheme_checks`     :mod:`sphkit.testing.scheme`: small runs (rest, conservation,
                          convergence)
:func:`scene_checks`      :mod:`sphkit.testing.scene`: geometry, domain, periodicity, probes
:func:`boundary_checks`   :mod:`sphkit.testing.boundary`: layers, wall pressure, fields
:func:`body_checks`       :mod:`sphkit.testing.body`: velocity, prescription, rest
:func:`probe_checks`      :mod:`sphkit.testing.probe`: shape, declared reads, read-only
========================  ====================================================================

Importing this package loads numpy and pydantic only (pytest, the engine, numba and scipy
are imported when a kit is asked for its checks or runs them), so plugins may import
:class:`Limit` from it at no cost.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from ._common import strict_call
from .body import body_checks
from .boundary import boundary_checks
from .kernel import KERNEL_H, kernel_checks
from .probe import probe_checks
from .rheology import LARGE_RATE, RATES, Limit, rheology_checks
from .scene import scene_checks
from .scheme import scheme_checks


def check_all(params: Iterable[Any]) -> None:
    """Run every check of a list returned by one of the ``*_checks`` functions outside pytest
    (e.g. in a notebook); raises the first failure."""
    for p in params:
        p.values[0]()


__all__ = ["KERNEL_H", "LARGE_RATE", "Limit", "RATES", "body_checks", "boundary_checks",
           "check_all", "kernel_checks", "probe_checks", "rheology_checks", "scene_checks",
           "scheme_checks", "strict_call"]

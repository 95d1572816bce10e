"""The rheology kit: named checks of a rheology plugin.

What a rheology plugin class provides to the kit (besides the :class:`~sphkit.api.plugins.Rheology`
interface):

``example_params: ClassVar[dict]`` (required)
    A valid parameter set, written as a config would write it. The parameter-dependent checks
    run at it (or at the ``example`` passed to :func:`rheology_checks`).
``max_viscosity(params) -> float`` (optional classmethod)
    An upper bound of mu (Pa s) over all shear rates (``inf`` if unbounded); checked.
``monotone`` (optional)
    ``"non_increasing"``, ``"non_decreasing"``, ``"constant"`` or ``None``, either as a class
    attribute or as a classmethod of the params (when the direction depends on them, e.g. on
    a power-law index).
``limits() -> Iterable[Limit]`` (optional classmethod)
    Documented limits as declarative :class:`Limit` records (parameter overrides, rates,
    expected mu); each becomes a check ``<name>-limit_<limit name>``.

Viscosities are in Pa s, shear rates in 1/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np

from sphkit.api.plugins import Options, Rheology

from ._common import _ROUND, options_checks, strict_call

#: shear rates (1/s) at which the rheology checks sample a model: 0 and 1e-12 ... 1e12
RATES = np.concatenate([[0.0], np.logspace(-12.0, 12.0, 241)])
#: the "very large rate" every model must survive (1/s)
LARGE_RATE = 1e12
#: vectorised and scalar evaluation may differ by a few ulps (SIMD vs scalar libm paths)
_SAME = 1e-14

MONOTONE_KINDS = ("non_increasing", "non_decreasing", "constant")


class Limit(NamedTuple):
    """A documented limit of a rheology, checked by :func:`rheology_checks`.

    ``overrides`` are merged into the example parameters (config keys, aliases allowed);
    at ``shear_rate`` (1/s, gamma_dot as the core passes it) the model must give ``expected``
    (Pa s): a number, the name of a parameter (e.g. ``"mu_0"``), or a callable
    ``expected(params, shear_rate) -> mu`` — within ``rtol`` / ``atol``.
    """

    name: str
    overrides: Mapping[str, Any]
    shear_rate: tuple[float, ...] | np.ndarray
    expected: float | str | Callable[[Any, np.ndarray], np.ndarray]
    rtol: float = 1e-9
    atol: float = 0.0


# -- helpers ---------------------------------------------------------------------------------
def _viscosity(cls: type[Rheology], rates: np.ndarray | float, params: Options) -> np.ndarray:
    try:
        out = strict_call(cls.viscosity, np.asarray(rates, dtype=np.float64), params)
    except (FloatingPointError, Warning) as exc:
        raise AssertionError(f"{cls.name}: viscosity raised a floating-point warning "
                             f"({type(exc).__name__}: {exc}) at shear rates {rates!r}") from exc
    return np.asarray(out)


def _assert_finite_positive(cls: type[Rheology], rates: np.ndarray, mu: np.ndarray) -> None:
    rates = np.atleast_1d(rates)
    mu_flat = np.atleast_1d(mu)
    bad = ~np.isfinite(mu_flat) | ~(mu_flat > 0.0)
    if bad.any():
        i = int(np.argmax(bad))
        raise AssertionError(f"{cls.name}: viscosity must be finite and > 0, got mu = "
                             f"{mu_flat[i]!r} Pa s at shear rate {rates[i]!r} 1/s")


def _monotone_of(cls: type[Rheology], params: Options) -> str | None:
    decl = getattr(cls, "monotone", None)
    if callable(decl):
        decl = decl(params)
    return decl


def _expected(limit: Limit, params: Options, rates: np.ndarray) -> np.ndarray:
    exp = limit.expected
    if isinstance(exp, str):
        return np.full(rates.shape, float(getattr(params, exp)))
    if callable(exp):
        return np.asarray(exp(params, rates), dtype=np.float64)
    return np.full(rates.shape, float(exp))


# -- rheology checks -------------------------------------------------------------------------
def _rheology_check_functions(cls: type[Rheology], example: Mapping[str, Any] | None
                              ) -> list[tuple[str, Callable[[], None]]]:
    checks: list[tuple[str, Callable[[], None]]] = []
    opts = cls.Options

    def metadata() -> None:
        for attr in ("name", "description", "citation"):
            value = getattr(cls, attr, "")
            assert isinstance(value, str) and value.strip(), \
                f"{cls.__qualname__}.{attr} must be a non-empty string"
        assert isinstance(opts, type) and issubclass(opts, Options), \
            f"{cls.name}: Options must subclass sphkit.api.plugins.Options"

    checks += [("metadata", metadata)]

    if example is None:
        example = getattr(cls, "example_params", None)
    if not isinstance(example, Mapping):
        def example_params() -> None:
            raise AssertionError(
                f"{cls.__qualname__} needs example_params: ClassVar[dict] (a valid parameter "
                "set, as a config writes it) so the parameter checks can run; or pass "
                "example= to rheology_checks")

        return [*checks, ("example_params", example_params)]
    example = dict(example)

    def params_with(**overrides: Any) -> Options:
        return opts.model_validate({**example, **overrides})

    # the option checks every kit shares; the example check keeps the rheology kit's id
    renamed = {"example_options_valid": "example_params_valid"}
    checks += [(renamed.get(name, name), fn) for name, fn in options_checks(cls, example)]

    def finite_at_zero() -> None:
        p = params_with()
        rates = np.zeros(3)
        _assert_finite_positive(cls, rates, _viscosity(cls, rates, p))

    def finite_at_large_rate() -> None:
        p = params_with()
        rates = np.array([LARGE_RATE, 10.0 * LARGE_RATE])
        _assert_finite_positive(cls, rates, _viscosity(cls, rates, p))

    def finite_over_range() -> None:
        p = params_with()
        _assert_finite_positive(cls, RATES, _viscosity(cls, RATES, p))

    def vectorised_matches_scalar() -> None:
        p = params_with()
        vec = _viscosity(cls, RATES, p)
        assert vec.shape == RATES.shape, (f"{cls.name}: viscosity of shape {RATES.shape} "
                                          f"returned shape {vec.shape}")
        grid = _viscosity(cls, RATES.reshape(2, -1), p)
        assert grid.shape == (2, RATES.size // 2), \
            f"{cls.name}: a 2-D rate array must give a 2-D result, got shape {grid.shape}"
        np.testing.assert_allclose(grid.ravel(), vec, rtol=_SAME, atol=0.0,
                                   err_msg=f"{cls.name}: 2-D input")
        for g, v in zip(RATES, vec, strict=True):
            one = _viscosity(cls, np.float64(g), p)
            assert np.ndim(one) == 0, f"{cls.name}: a scalar rate must give a scalar mu"
            single = _viscosity(cls, np.array([g]), p)
            for other in (float(one), float(single[0])):
                assert abs(other - v) <= _SAME * abs(v), (
                    f"{cls.name}: at shear rate {g!r} 1/s the vectorised result {v!r} differs "
                    f"from the scalar call {float(one)!r} / length-1 call {float(single[0])!r}")

    checks += [("finite_at_zero", finite_at_zero),
               ("finite_at_large_rate", finite_at_large_rate),
               ("finite_over_range", finite_over_range),
               ("vectorised_matches_scalar", vectorised_matches_scalar)]

    if not cls.needs_strain_rate:
        def constant_when_rate_independent() -> None:
            p = params_with()
            mu = _viscosity(cls, RATES, p)
            const = cls.constant_viscosity(p)
            assert const is not None and np.all(mu == const), (
                f"{cls.name}: needs_strain_rate = False, but mu varies with the shear rate "
                f"({mu.min()!r} ... {mu.max()!r} Pa s)")

        checks.append(("constant_when_rate_independent", constant_when_rate_independent))

    if "shear_rate" in opts.model_fields:
        def shear_rate_convention() -> None:
            as_d = params_with(shear_rate="D_norm")
            as_g = params_with(shear_rate="gamma_dot")
            got = _viscosity(cls, RATES, as_d)
            want = _viscosity(cls, RATES / math.sqrt(2.0), as_g)
            np.testing.assert_allclose(
                got, want, rtol=1e-13, atol=0.0,
                err_msg=f"{cls.name}: shear_rate = 'D_norm' must evaluate the formula at "
                        "gamma_dot / sqrt(2)")

        checks.append(("shear_rate_convention", shear_rate_convention))

    if getattr(cls, "monotone", None) is not None:
        def monotone() -> None:
            p = params_with()
            kind = _monotone_of(cls, p)
            if kind is None:
                return
            assert kind in MONOTONE_KINDS, \
                f"{cls.name}: monotone = {kind!r}, expected one of {MONOTONE_KINDS} or None"
            mu = _viscosity(cls, RATES, p)
            step = np.diff(mu)
            slack = _ROUND * np.maximum(np.abs(mu[1:]), np.abs(mu[:-1]))
            if kind in ("non_increasing", "constant"):
                bad = step > slack
                _report_order(cls, kind, bad, mu)
            if kind in ("non_decreasing", "constant"):
                bad = step < -slack
                _report_order(cls, kind, bad, mu)

        checks.append(("monotone", monotone))

    if callable(getattr(cls, "max_viscosity", None)):
        def max_viscosity_bounds() -> None:
            p = params_with()
            bound = float(cls.max_viscosity(p))
            assert bound > 0.0 and not math.isnan(bound), \
                f"{cls.name}: max_viscosity must be > 0 (inf if unbounded), got {bound!r}"
            mu = _viscosity(cls, RATES, p)
            over = mu > bound * (1.0 + _ROUND)
            assert not over.any(), (
                f"{cls.name}: mu = {mu[over][0]!r} Pa s at shear rate {RATES[over][0]!r} 1/s "
                f"exceeds max_viscosity = {bound!r} Pa s")

        checks.append(("max_viscosity_bounds", max_viscosity_bounds))

    limits_fn = getattr(cls, "limits", None)
    if callable(limits_fn):
        for item in limits_fn():
            limit = item if isinstance(item, Limit) else Limit(*item)
            checks.append((f"limit_{limit.name}", _limit_check(cls, limit, params_with)))
    return checks


def _report_order(cls: type[Rheology], kind: str, bad: np.ndarray, mu: np.ndarray) -> None:
    if bad.any():
        i = int(np.argmax(bad))
        raise AssertionError(
            f"{cls.name}: declared {kind}, but mu goes from {mu[i]!r} Pa s at shear rate "
            f"{RATES[i]!r} 1/s to {mu[i + 1]!r} Pa s at {RATES[i + 1]!r} 1/s")


def _limit_check(cls: type[Rheology], limit: Limit,
                 params_with: Callable[..., Options]) -> Callable[[], None]:
    def check() -> None:
        p = params_with(**dict(limit.overrides))
        rates = np.asarray(limit.shear_rate, dtype=np.float64)
        got = _viscosity(cls, rates, p)
        _assert_finite_positive(cls, rates, got)
        np.testing.assert_allclose(
            got, _expected(limit, p, rates), rtol=limit.rtol, atol=limit.atol,
            err_msg=f"{cls.name}: limit {limit.name!r} with {dict(limit.overrides)!r} at "
                    f"shear rates {rates!r} 1/s")

    return check


def rheology_checks(rheology_cls: type[Rheology], example: Mapping[str, Any] | None = None,
                    label: str | None = None) -> list[Any]:
    """The conformance checks of a rheology plugin, as ``pytest.param`` objects.

    ``example`` replaces the class's ``example_params`` (to check a second parameter set, e.g.
    another regularisation); ``label`` replaces the plugin name in the ids. Ids are
    ``"<label>-<check>"``.
    """
    import pytest

    label = label or rheology_cls.name or rheology_cls.__qualname__
    return [pytest.param(fn, id=f"{label}-{name}")
            for name, fn in _rheology_check_functions(rheology_cls, example)]



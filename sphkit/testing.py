"""The conformance kit for plugin authors: named, pytest-parametrizable checks per plugin kind.

One entry point per kind, in the style of scikit-learn's ``parametrize_with_checks``::

    import pytest
    from sphkit.testing import kernel_checks, rheology_checks

    @pytest.mark.parametrize("check", rheology_checks(MyRheology))
    def test_my_rheology(check):
        check()

    @pytest.mark.parametrize("check", kernel_checks(MyKernel))
    def test_my_kernel(check):
        check()

Each item is a ``pytest.param`` wrapping a zero-argument callable that raises
``AssertionError`` with a readable message when the plugin breaks a rule; its id is
``"<plugin name>-<check name>"`` (e.g. ``carreau_yasuda-finite_at_zero``).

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

This module imports pytest only inside the two entry points, so plugins may import
:class:`Limit` from it at no cost.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping
from typing import Any, NamedTuple

import numpy as np
from pydantic import BaseModel, ValidationError

from sphkit.api.plugins import Kernel, Options, Rheology

#: shear rates (1/s) at which the rheology checks sample a model: 0 and 1e-12 ... 1e12
RATES = np.concatenate([[0.0], np.logspace(-12.0, 12.0, 241)])
#: the "very large rate" every model must survive (1/s)
LARGE_RATE = 1e12
#: relative slack allowed for rounding in ordering and bound checks
_ROUND = 1e-12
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
def strict_call(fn: Callable[..., Any], *args: Any) -> Any:
    """Call ``fn`` with every Python warning and every numpy floating-point issue an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            return fn(*args)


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


def _field_keys(model: type[BaseModel], name: str) -> set[str]:
    info = model.model_fields[name]
    return {name} | ({info.alias} if info.alias else set())


def _loc_names(exc: ValidationError) -> set[str]:
    return {str(p) for err in exc.errors() for p in err["loc"]}


def _bounds(info: Any) -> dict[str, float]:
    """Numeric constraints (gt, ge, lt, le) of a pydantic field."""
    found: dict[str, float] = {}
    for meta in info.metadata:
        for key in ("gt", "ge", "lt", "le"):
            value = getattr(meta, key, None)
            if isinstance(value, int | float) and not isinstance(value, bool):
                found[key] = float(value)
    return found


def _violations(bounds: dict[str, float]) -> list[float]:
    """Values that break each bound."""
    out = []
    for key, v in bounds.items():
        step = max(1.0, abs(v))
        if key == "gt":
            out += [v, v - step]
        elif key == "ge":
            out.append(v - step)
        elif key == "lt":
            out += [v, v + step]
        else:
            out.append(v + step)
    return out


def _accepts_float(info: Any) -> bool:
    ann = info.annotation
    return ann is float or "float" in str(ann)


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

    def options_documented() -> None:
        missing = [n for n, info in opts.model_fields.items() if not info.description]
        assert not missing, (f"{cls.name}: every option needs description= (with its unit); "
                             f"missing for {', '.join(missing)}")

    checks += [("metadata", metadata), ("options_documented", options_documented)]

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

    def example_params_valid() -> None:
        try:
            opts.model_validate(example)
        except ValidationError as exc:
            raise AssertionError(f"{cls.name}: example parameters {example!r} do not "
                                 f"validate:\n{exc}") from exc

    def options_forbid_unknown_keys() -> None:
        key = "not_a_parameter_of_" + cls.name
        try:
            opts.model_validate({**example, key: 1.0})
        except ValidationError as exc:
            assert key in _loc_names(exc), f"{cls.name}: the error does not name {key!r}"
            return
        raise AssertionError(f"{cls.name}: Options accepted an unknown key {key!r}")

    def options_reject_out_of_range() -> None:
        for name, info in opts.model_fields.items():
            for bad in _violations(_bounds(info)):
                try:
                    opts.model_validate({**_without(example, opts, name), name: bad})
                except ValidationError as exc:
                    assert _field_keys(opts, name) & _loc_names(exc), (
                        f"{cls.name}: {name} = {bad!r} was rejected, but the error does not "
                        f"name the field:\n{exc}")
                    continue
                raise AssertionError(f"{cls.name}: {name} = {bad!r} breaks the field's "
                                     f"declared bounds {_bounds(info)} but was accepted")

    def options_reject_nan() -> None:
        for name, info in opts.model_fields.items():
            if not _accepts_float(info):
                continue
            for bad in (math.nan, math.inf):
                try:
                    opts.model_validate({**_without(example, opts, name), name: bad})
                except ValidationError:
                    continue
                raise AssertionError(f"{cls.name}: {name} = {bad!r} was accepted; use "
                                     "Field(allow_inf_nan=False)")

    checks += [("example_params_valid", example_params_valid),
               ("options_forbid_unknown_keys", options_forbid_unknown_keys),
               ("options_reject_out_of_range", options_reject_out_of_range),
               ("options_reject_nan", options_reject_nan)]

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


def _without(example: Mapping[str, Any], model: type[BaseModel], name: str) -> dict[str, Any]:
    """The example without the field ``name`` under any of its keys (name or alias)."""
    keys = _field_keys(model, name)
    return {k: v for k, v in example.items() if k not in keys}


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


# -- kernel checks ---------------------------------------------------------------------------
#: smoothing lengths (m) the kernel checks use: a unit one and a small, non-round one
KERNEL_H = (1.0, 0.013)


def _kernel_check_functions(cls: type[Kernel]) -> list[tuple[str, Callable[[], None]]]:
    from scipy.integrate import quad

    from sphkit.sph.kernel_ops import kernel_ops

    def ops() -> Any:
        return kernel_ops(cls)

    def grid(h: float, support: float, n: int = 401) -> np.ndarray:
        return np.linspace(0.0, support * h, n)

    def normalisation() -> None:
        k = ops()
        for h in KERNEL_H:
            # integrate piecewise between multiples of h / 2 (where piecewise kernels switch)
            edges = np.linspace(0.0, k.support * h, int(round(2 * k.support)) + 1)
            total = 0.0
            for a, b in zip(edges[:-1], edges[1:], strict=True):
                part, _ = quad(lambda r, h=h: 2.0 * math.pi * r * k.w(r, h), a, b,
                               epsabs=1e-14, epsrel=1e-13, limit=200)
                total += part
            assert abs(total - 1.0) <= 1e-8, (
                f"{cls.name}: the 2-D integral of W over the plane is {total!r} at h = {h} m, "
                f"not 1 (|error| {abs(total - 1.0):.3e}); check sigma2d = {cls.sigma2d!r}")

    def compact_support() -> None:
        k = ops()
        for h in KERNEL_H:
            for r in k.support * h * np.array([1.0, 1.0 + 1e-12, 1.5, 3.0, 100.0]):
                w, dw = k.w(float(r), h), k.dwdr(float(r), h)
                assert w == 0.0 and dw == 0.0, (
                    f"{cls.name}: W = {w!r}, dW/dr = {dw!r} at r = {r!r} m >= support * h "
                    f"= {k.support * h!r} m (must be exactly 0)")

    def gradient_matches_finite_difference() -> None:
        k = ops()
        for h in KERNEL_H:
            r = np.linspace(0.02, k.support - 0.02, 197) * h
            eps = 1e-5 * h
            fd = np.array([(k.w(x + eps, h) - k.w(x - eps, h)) / (2.0 * eps) for x in r])
            dw = np.array([k.dwdr(x, h) for x in r])
            scale = float(np.max(np.abs(dw)))
            assert scale > 0.0, f"{cls.name}: dW/dr is zero everywhere"
            np.testing.assert_allclose(
                dw, fd, rtol=1e-5, atol=1e-5 * scale,
                err_msg=f"{cls.name}: dwdr disagrees with central differences of w "
                        f"(h = {h} m); is df the derivative of f in q = r / h?")

    def non_negative_non_increasing() -> None:
        k = ops()
        for h in KERNEL_H:
            r = grid(h, k.support, 2001)
            w = np.array([k.w(x, h) for x in r])
            assert np.all(w >= 0.0), (f"{cls.name}: W < 0 at r = "
                                      f"{r[np.argmax(w < 0.0)]!r} m (h = {h} m)")
            rise = np.diff(w) > _ROUND * w[0]
            assert not rise.any(), (f"{cls.name}: W increases with r near r = "
                                    f"{r[np.argmax(rise)]!r} m (h = {h} m)")
            assert w[0] > 0.0, f"{cls.name}: W(0) must be > 0"

    def symmetric_at_origin() -> None:
        k = ops()
        for h in KERNEL_H:
            r = grid(h, k.support)
            scale = max(abs(k.dwdr(x, h)) for x in r)
            d0 = k.dwdr(0.0, h)
            assert abs(d0) <= 1e-8 * scale, (
                f"{cls.name}: dW/dr(0) = {d0!r} (h = {h} m); a smooth radial kernel has zero "
                "slope at the origin")

    return [("normalisation", normalisation),
            ("compact_support", compact_support),
            ("gradient_matches_finite_difference", gradient_matches_finite_difference),
            ("non_negative_non_increasing", non_negative_non_increasing),
            ("symmetric_at_origin", symmetric_at_origin)]


def kernel_checks(kernel_cls: type[Kernel], label: str | None = None) -> list[Any]:
    """The conformance checks of a kernel plugin, as ``pytest.param`` objects.

    Ids are ``"<kernel name>-<check>"``. Kernels are compiled through
    :func:`sphkit.sph.kernel_ops.kernel_ops`, exactly as the core uses them.
    """
    import pytest

    label = label or kernel_cls.name or kernel_cls.__qualname__
    return [pytest.param(fn, id=f"{label}-{name}")
            for name, fn in _kernel_check_functions(kernel_cls)]


def check_all(params: Iterable[Any]) -> None:
    """Run every check of a list returned by :func:`rheology_checks` or :func:`kernel_checks`
    outside pytest (e.g. in a notebook); raises the first failure."""
    for p in params:
        p.values[0]()


__all__ = ["KERNEL_H", "LARGE_RATE", "Limit", "RATES", "check_all", "kernel_checks",
           "rheology_checks", "strict_call"]

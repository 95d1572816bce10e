"""The kernel kit: named checks of a smoothing-kernel plugin (lengths in m, W in 1/m^2)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from sphkit.api.plugins import Kernel

from ._common import _ROUND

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

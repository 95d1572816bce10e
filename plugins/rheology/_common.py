"""Shared pieces of the built-in generalised-Newtonian rheologies.

* :class:`ShearRateOptions` and :func:`model_rate` (defined in :mod:`sphkit.api.plugins`,
  re-exported here): the ``shear_rate`` convention field every shear-rate-dependent built-in
  carries (see docs/rheology.md, "Which shear rate").
* overflow- and underflow-free building blocks (``softplus``, ``safe_exp``, ``log_rate``,
  ``papanastasiou_factor``) so that every model is finite, positive and silent (no numpy
  floating-point warnings, even under ``np.errstate(all="raise")``) from a shear rate of 0
  up to 1e12 1/s and beyond.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field

from sphkit.api.plugins import INV_SQRT2, ShearRateOptions, model_rate

__all__ = ["INV_SQRT2", "ShearRateOptions", "log_rate", "model_rate", "non_negative",
           "papanastasiou_factor", "positive", "safe_exp", "softplus"]

#: exponents are clipped to this range before ``exp`` so it neither overflows nor underflows
#: (exp(-700) ~ 1e-304 is still a normal double)
_EXP_LO, _EXP_HI = -700.0, 700.0

#: beyond |t| > 40, log(1 + e^t) equals max(t, 0) to double precision (e^-40 ~ 4e-18)
_SOFTPLUS_CUT = 40.0

#: beyond m * gamma_dot > 40, 1 - exp(-m gamma_dot) equals 1 to double precision
_PAPANASTASIOU_CUT = 40.0


def log_rate(g: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """``(positive, log(scale * g))`` without forming the product (no under/overflow).

    Where g == 0 the log is returned as -inf (``positive`` is False there).
    ``scale`` must be > 0.
    """
    positive = g > 0.0
    safe = np.where(positive, g, 1.0)
    return positive, np.where(positive, math.log(scale) + np.log(safe), -np.inf)


def softplus(t: np.ndarray) -> np.ndarray:
    """log(1 + exp(t)) for any t in [-inf, inf], exact to double precision, no warnings."""
    tc = np.clip(t, -_SOFTPLUS_CUT, _SOFTPLUS_CUT)
    return np.where(t > _SOFTPLUS_CUT, t, np.log1p(np.exp(tc)))


def safe_exp(x: np.ndarray) -> np.ndarray:
    """exp(x) with x clipped to [-700, 700]: positive, finite, never a floating-point warning."""
    return np.exp(np.clip(x, _EXP_LO, _EXP_HI))


def papanastasiou_factor(g: np.ndarray, m: float) -> np.ndarray:
    """(1 - exp(-m g)) / g in s, with its limit m at g = 0 (Papanastasiou 1987).

    Evaluated as m * phi(m g), phi(z) = -expm1(-z) / z (phi(0) = 1, phi(z) = 1/z for z > 40),
    so there is no 0/0 at rest and no cancellation at small g.
    """
    z = m * g
    small = z <= _PAPANASTASIOU_CUT
    zs = np.where(small & (z > 0.0), z, 1.0)
    phi_small = np.where(z > 0.0, -np.expm1(-zs) / zs, 1.0)
    zl = np.where(small, 1.0, z)
    return m * np.where(small, phi_small, 1.0 / zl)


def positive(description: str, **kwargs: Any) -> Any:
    """A required (unless ``default=`` is given) float Field > 0 that rejects inf and NaN."""
    return Field(gt=0.0, allow_inf_nan=False, description=description, **kwargs)


def non_negative(description: str, **kwargs: Any) -> Any:
    """A float Field >= 0 that rejects inf and NaN."""
    return Field(ge=0.0, allow_inf_nan=False, description=description, **kwargs)

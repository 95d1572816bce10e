"""Cross generalised-Newtonian fluid.

    mu = mu_inf + (mu_0 - mu_inf) / (1 + (K g)^m)

g is the shear rate in the convention chosen by ``shear_rate`` (see docs/rheology.md).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import model_validator

from sphkit.api.plugins import Rheology
from sphkit_plugins.rheology._common import (
    ShearRateOptions,
    log_rate,
    model_rate,
    non_negative,
    positive,
    safe_exp,
    softplus,
)


class CrossParams(ShearRateOptions):
    """Parameters of :class:`Cross`."""

    mu_0: float = positive("zero-shear-rate viscosity mu_0, Pa s")
    mu_inf: float = non_negative("infinite-shear-rate viscosity mu_inf, Pa s (<= mu_0)")
    K: float = non_negative("Cross time constant K, s (1/K is the rate where thinning "
                            "starts; 0 gives the Newtonian mu_0)")
    m: float = positive("Cross rate exponent m, dimensionless")

    @model_validator(mode="after")
    def _mu_order(self) -> CrossParams:
        if self.mu_inf > self.mu_0:
            raise ValueError(f"mu_inf ({self.mu_inf} Pa s) must not exceed mu_0 "
                             f"({self.mu_0} Pa s)")
        return self


class Cross(Rheology):
    """mu = mu_inf + (mu_0 - mu_inf) / (1 + (K g)^m), Pa s.

    Evaluated as mu_inf + exp(log(mu_0 - mu_inf) - log(1 + exp(m log(K g)))), free of
    overflow and underflow at any rate.
    """

    name = "cross"
    description = "Cross shear-thinning fluid (mu_0, mu_inf, K, m)"
    citation = "Cross (1965), J. Colloid Sci. 20:417-437"
    Options = CrossParams
    needs_strain_rate = True
    monotone: ClassVar[str] = "non_increasing"
    #: the parameter values of the reference study's Cross case (illustrative)
    example_params: ClassVar[dict[str, Any]] = {
        "mu_0": 135.0, "mu_inf": 5.0, "K": 0.036, "m": 0.9}

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: CrossParams) -> np.ndarray:
        g = model_rate(shear_rate, params)
        dmu = params.mu_0 - params.mu_inf
        if dmu == 0.0 or params.K == 0.0:
            return np.full(g.shape, params.mu_0)
        _, log_x = log_rate(g, params.K)
        return params.mu_inf + safe_exp(math.log(dmu) - softplus(params.m * log_x))

    @classmethod
    def constant_viscosity(cls, params: CrossParams) -> float | None:
        """mu_0 at the Newtonian limits K = 0 or mu_0 = mu_inf; else None."""
        if params.mu_0 == params.mu_inf or params.K == 0.0:
            return params.mu_0
        return None

    @classmethod
    def max_viscosity(cls, params: CrossParams) -> float:
        """mu_0: mu falls monotonically from mu_0 (rest) towards mu_inf."""
        return params.mu_0

    @classmethod
    def limits(cls) -> list[Any]:
        """K -> 0 and rest give mu_0; large rates give mu_inf; mu_0 = mu_inf is Newtonian."""
        from sphkit.testing import RATES, Limit

        def cross(p: CrossParams, g: np.ndarray) -> np.ndarray:
            g = model_rate(g, p)
            return p.mu_inf + (p.mu_0 - p.mu_inf) / (1.0 + (p.K * g) ** p.m)

        moderate = np.logspace(-3.0, 4.0, 29)
        base = {"mu_0": 135.0, "mu_inf": 5.0, "K": 0.036, "m": 0.9}
        return [
            Limit("zero_rate_gives_mu_0", {}, (0.0,), "mu_0", rtol=1e-14),
            Limit("K_to_zero_gives_mu_0", {"K": 1e-15, "m": 2.0}, (0.0, 1e-3, 1.0, 1e3, 1e6),
                  "mu_0", rtol=1e-13),
            Limit("large_rate_gives_mu_inf", {**base, "m": 1.0}, (1e12,), "mu_inf", rtol=1e-6),
            Limit("equal_viscosities_is_newtonian", {"mu_0": 7.0, "mu_inf": 7.0}, RATES, 7.0,
                  rtol=1e-15),
            Limit("half_way_at_rate_one_over_K", {**base, "K": 0.5, "shear_rate": "gamma_dot"},
                  (2.0,),
                  lambda p, g: np.full(g.shape, 0.5 * (p.mu_0 + p.mu_inf)), rtol=1e-13),
            Limit("matches_textbook_formula", {}, moderate, cross, rtol=1e-13),
        ]

"""Carreau-Yasuda generalised-Newtonian fluid (the reference paper's sand rheology).

    mu = mu_inf + (mu_0 - mu_inf) [1 + (lambda g)^a]^((n - 1) / a)

g is the shear rate in the convention chosen by ``shear_rate`` (see docs/rheology.md); a = 2
is the Carreau (1972) model, general a is Yasuda's (1981) extension.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import ConfigDict, Field, model_validator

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


class CarreauYasudaParams(ShearRateOptions):
    """Parameters of :class:`CarreauYasuda`; in a config the time constant is ``lambda``."""

    model_config = ConfigDict(serialize_by_alias=True)

    mu_0: float = positive("zero-shear-rate viscosity mu_0, Pa s")
    mu_inf: float = non_negative("infinite-shear-rate viscosity mu_inf, Pa s (<= mu_0)")
    lambda_: float = Field(
        alias="lambda", ge=0.0, allow_inf_nan=False,
        description="time constant lambda, s (1/lambda is the rate where thinning starts; "
                    "0 gives the Newtonian mu_0); written 'lambda' in a config")
    n: float = positive("power-law index n, dimensionless (< 1 shear-thinning, 1 Newtonian, "
                        "> 1 shear-thickening)")
    a: float = positive("Yasuda transition exponent a, dimensionless (2: Carreau)",
                        default=2.0)

    @model_validator(mode="after")
    def _mu_order(self) -> CarreauYasudaParams:
        if self.mu_inf > self.mu_0:
            raise ValueError(f"mu_inf ({self.mu_inf} Pa s) must not exceed mu_0 "
                             f"({self.mu_0} Pa s)")
        return self


class CarreauYasuda(Rheology):
    """mu = mu_inf + (mu_0 - mu_inf) [1 + (lambda g)^a]^((n-1)/a), Pa s.

    Evaluated in log space, (mu_0 - mu_inf) exp(((n-1)/a) log(1 + exp(a log(lambda g)))),
    so neither (lambda g)^a nor its power can overflow or underflow at any rate.
    """

    name = "carreau_yasuda"
    description = "Carreau-Yasuda shear-thinning fluid (mu_0, mu_inf, lambda, n, a)"
    citation = ("Carreau (1972), Trans. Soc. Rheol. 16:99-127; Yasuda, Armstrong & Cohen "
                "(1981), Rheol. Acta 20:163-178")
    Options = CarreauYasudaParams
    needs_strain_rate = True
    #: the reference paper's sand (mu_0 = 135, mu_inf = 5 Pa s, lambda = 0.036 s, n = 0.9)
    example_params: ClassVar[dict[str, Any]] = {
        "mu_0": 135.0, "mu_inf": 5.0, "lambda": 0.036, "n": 0.9}

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: CarreauYasudaParams) -> np.ndarray:
        g = model_rate(shear_rate, params)
        dmu = params.mu_0 - params.mu_inf
        if dmu == 0.0 or params.lambda_ == 0.0 or params.n == 1.0:
            return np.full(g.shape, params.mu_0)
        _, log_x = log_rate(g, params.lambda_)
        power = (params.n - 1.0) / params.a
        return params.mu_inf + safe_exp(math.log(dmu) + power * softplus(params.a * log_x))

    @classmethod
    def constant_viscosity(cls, params: CarreauYasudaParams) -> float | None:
        """mu_0 at the Newtonian limits lambda = 0, n = 1 or mu_0 = mu_inf; else None."""
        if params.mu_0 == params.mu_inf or params.lambda_ == 0.0 or params.n == 1.0:
            return params.mu_0
        return None

    @classmethod
    def max_viscosity(cls, params: CarreauYasudaParams) -> float:
        """mu_0 when n <= 1 (mu falls from mu_0 towards mu_inf); inf when n > 1 (unbounded)."""
        return params.mu_0 if params.n <= 1.0 else math.inf

    @classmethod
    def monotone(cls, params: CarreauYasudaParams) -> str:
        """Shear-thinning for n < 1, thickening for n > 1, constant for n = 1."""
        if params.n == 1.0 or params.mu_0 == params.mu_inf or params.lambda_ == 0.0:
            return "constant"
        return "non_increasing" if params.n < 1.0 else "non_decreasing"

    @classmethod
    def limits(cls) -> list[Any]:
        """n = 1 and lambda -> 0 give mu_0; large rates and lambda -> inf give mu_inf."""
        from sphkit.testing import RATES, Limit

        def carreau(p: CarreauYasudaParams, g: np.ndarray) -> np.ndarray:
            # the textbook formula, safe at these moderate rates
            g = model_rate(g, p)
            return p.mu_inf + (p.mu_0 - p.mu_inf) * (1.0 + (p.lambda_ * g) ** p.a) ** (
                (p.n - 1.0) / p.a)

        moderate = np.logspace(-3.0, 4.0, 29)
        base = {"mu_0": 135.0, "mu_inf": 5.0, "lambda": 0.036, "a": 2.0}
        return [
            Limit("n_one_is_newtonian_mu_0", {"n": 1.0}, RATES, "mu_0", rtol=1e-15),
            Limit("equal_viscosities_is_newtonian", {"mu_0": 7.0, "mu_inf": 7.0}, RATES, 7.0,
                  rtol=1e-15),
            Limit("lambda_to_zero_gives_mu_0", {"lambda": 1e-300}, (0.0, 1e-3, 1.0, 1e3, 1e6),
                  "mu_0", rtol=1e-13),
            Limit("zero_rate_gives_mu_0", {}, (0.0,), "mu_0", rtol=1e-14),
            Limit("large_rate_gives_mu_inf", {**base, "n": 0.2}, (1e12,), "mu_inf", rtol=1e-6),
            Limit("lambda_to_infinity_gives_mu_inf", {**base, "n": 0.2, "lambda": 1e12}, (1.0, 1e3),
                  "mu_inf", rtol=1e-6),
            Limit("matches_textbook_formula", {}, moderate, carreau, rtol=1e-13),
            Limit("matches_textbook_formula_yasuda_a", {"a": 0.7, "n": 0.3}, moderate, carreau,
                  rtol=1e-13),
        ]

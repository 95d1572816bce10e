"""Ostwald-de Waele power-law fluid with a viscosity floor and cap.

    mu = clip(K g^(n-1), mu_min, mu_max)

Unclipped, mu is infinite at rest for n < 1 and zero at rest for n > 1; the floor and cap
make it finite and positive at every rate. g is the shear rate in the convention chosen by
``shear_rate`` (see docs/rheology.md).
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
    positive,
    safe_exp,
)


class PowerLawParams(ShearRateOptions):
    """Parameters of :class:`PowerLaw`."""

    K: float = positive("consistency K, Pa s^n")
    n: float = positive("flow index n, dimensionless (< 1 shear-thinning, 1 Newtonian, "
                        "> 1 shear-thickening)")
    mu_min: float = positive("viscosity floor mu_min, Pa s (reached at large rates for n < 1, "
                             "at rest for n > 1)", default=1e-6)
    mu_max: float = positive("viscosity cap mu_max, Pa s (reached at rest for n < 1, at large "
                             "rates for n > 1; it sets the viscous time step)", default=1e6)

    @model_validator(mode="after")
    def _floor_below_cap(self) -> PowerLawParams:
        if not self.mu_min < self.mu_max:
            raise ValueError(f"mu_min ({self.mu_min} Pa s) must be less than mu_max "
                             f"({self.mu_max} Pa s)")
        return self


class PowerLaw(Rheology):
    """clip(K g^(n-1), mu_min, mu_max), Pa s."""

    name = "power_law"
    description = "Ostwald-de Waele power law (K, n) with floor mu_min and cap mu_max"
    citation = ("Ostwald (1925), Kolloid-Z. 36:99-117; de Waele (1923), J. Oil Colour Chem. "
                "Assoc. 6:33-88")
    Options = PowerLawParams
    needs_strain_rate = True
    example_params: ClassVar[dict[str, Any]] = {"K": 10.0, "n": 0.5}

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: PowerLawParams) -> np.ndarray:
        g = model_rate(shear_rate, params)
        lo, hi = params.mu_min, params.mu_max
        if params.n == 1.0:
            return np.full(g.shape, min(max(params.K, lo), hi))
        _, log_g = log_rate(g, 1.0)
        expo = math.log(params.K) + (params.n - 1.0) * log_g  # +-inf at g = 0
        expo = np.clip(expo, math.log(lo) - 1.0, math.log(hi) + 1.0)
        return np.clip(safe_exp(expo), lo, hi)

    @classmethod
    def constant_viscosity(cls, params: PowerLawParams) -> float | None:
        """K clipped to [mu_min, mu_max] at n = 1 (Newtonian); else None."""
        if params.n == 1.0:
            return min(max(params.K, params.mu_min), params.mu_max)
        return None

    @classmethod
    def max_viscosity(cls, params: PowerLawParams) -> float:
        """mu_max (the cap is reached at one end of the rate range unless n = 1)."""
        if params.n == 1.0:
            return min(max(params.K, params.mu_min), params.mu_max)
        return params.mu_max

    @classmethod
    def monotone(cls, params: PowerLawParams) -> str:
        """Non-increasing for n < 1, non-decreasing for n > 1, constant for n = 1."""
        if params.n == 1.0:
            return "constant"
        return "non_increasing" if params.n < 1.0 else "non_decreasing"

    @classmethod
    def limits(cls) -> list[Any]:
        """n = 1 is Newtonian K; rest gives the cap (n < 1) or floor (n > 1); in between it
        is K g^(n-1)."""
        from sphkit.testing import RATES, Limit

        def power_law(p: PowerLawParams, g: np.ndarray) -> np.ndarray:
            g = model_rate(g, p)
            return np.clip(p.K * g ** (p.n - 1.0), p.mu_min, p.mu_max)

        moderate = np.logspace(-3.0, 4.0, 29)
        wide = {"mu_min": 1e-6, "mu_max": 1e6}
        return [
            Limit("n_one_is_newtonian_K", {**wide, "n": 1.0, "K": 3.0}, RATES, 3.0,
                  rtol=1e-15),
            Limit("rest_gives_cap_when_thinning", {"n": 0.5}, (0.0,), "mu_max", rtol=1e-15),
            Limit("rest_gives_floor_when_thickening", {"n": 1.5}, (0.0,), "mu_min",
                  rtol=1e-15),
            Limit("large_rate_gives_floor_when_thinning", {"n": 0.5}, (1e300,), "mu_min",
                  rtol=1e-15),
            Limit("thinning_matches_formula", {**wide, "n": 0.5, "K": 10.0}, moderate,
                  power_law, rtol=1e-13),
            Limit("thickening_matches_formula", {**wide, "n": 1.5, "K": 10.0}, moderate,
                  power_law, rtol=1e-13),
        ]

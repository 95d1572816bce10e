"""Herschel-Bulkley viscoplastic fluid, Papanastasiou-regularised, with a viscosity cap.

    mu = min( K g^(n-1) + tau_y (1 - exp(-m g)) / g,  mu_max )

The yield term has the finite limit tau_y m at g = 0; the power-law term K g^(n-1) is
unbounded at rest for n < 1, hence the cap mu_max. g is the shear rate in the convention
chosen by ``shear_rate`` (see docs/rheology.md).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from sphkit.api.plugins import Rheology
from sphkit_plugins.rheology._common import (
    ShearRateOptions,
    log_rate,
    model_rate,
    non_negative,
    papanastasiou_factor,
    positive,
    safe_exp,
)


class HerschelBulkleyParams(ShearRateOptions):
    """Parameters of :class:`HerschelBulkley`."""

    tau_y: float = non_negative("yield stress tau_y, Pa")
    K: float = positive("consistency K, Pa s^n")
    n: float = positive("flow index n, dimensionless (< 1 shear-thinning)")
    m: float = positive("Papanastasiou stress-growth exponent m, s (mu at rest from the "
                        "yield term is tau_y m)")
    mu_max: float = positive("viscosity cap mu_max, Pa s (bounds K g^(n-1) at rest for n < 1; "
                             "it sets the viscous time step, so keep it physical)",
                             default=1e6)


class HerschelBulkley(Rheology):
    """min(K g^(n-1) + tau_y (1 - exp(-m g)) / g, mu_max), Pa s."""

    name = "herschel_bulkley"
    description = "Herschel-Bulkley (tau_y, K, n), Papanastasiou-regularised, capped at mu_max"
    citation = ("Herschel & Bulkley (1926), Kolloid-Z. 39:291-300; regularisation: "
                "Papanastasiou (1987), J. Rheol. 31:385-404")
    Options = HerschelBulkleyParams
    needs_strain_rate = True
    example_params: ClassVar[dict[str, Any]] = {
        "tau_y": 100.0, "K": 10.0, "n": 0.5, "m": 1000.0}

    @classmethod
    def _power_term(cls, g: np.ndarray, params: HerschelBulkleyParams) -> np.ndarray:
        """K g^(n-1) in Pa s, kept within [1e-304, mu_max] (its value at g = 0 is the limit)."""
        if params.n == 1.0:
            return np.full(g.shape, min(params.K, params.mu_max))
        _, log_g = log_rate(g, 1.0)
        expo = math.log(params.K) + (params.n - 1.0) * log_g  # +-inf at g = 0
        return safe_exp(np.minimum(expo, math.log(params.mu_max)))

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: HerschelBulkleyParams) -> np.ndarray:
        g = model_rate(shear_rate, params)
        mu = cls._power_term(g, params) + params.tau_y * papanastasiou_factor(g, params.m)
        return np.minimum(mu, params.mu_max)

    @classmethod
    def constant_viscosity(cls, params: HerschelBulkleyParams) -> float | None:
        """min(K, mu_max) at tau_y = 0 and n = 1 (Newtonian); else None."""
        if params.tau_y == 0.0 and params.n == 1.0:
            return min(params.K, params.mu_max)
        return None

    @classmethod
    def max_viscosity(cls, params: HerschelBulkleyParams) -> float:
        """mu_max; for n = 1 the tighter min(mu_max, K + tau_y m)."""
        if params.n == 1.0:
            return min(params.mu_max, params.K + params.tau_y * params.m)
        return params.mu_max

    @classmethod
    def monotone(cls, params: HerschelBulkleyParams) -> str | None:
        """Non-increasing for n <= 1; for n > 1 mu falls then rises (no declared order)."""
        return "non_increasing" if params.n <= 1.0 else None

    @classmethod
    def limits(cls) -> list[Any]:
        """tau_y = 0 and n = 1 is Newtonian K; tau_y = 0 is a capped power law; n = 1 is
        Papanastasiou-Bingham with mu_p = K."""
        from sphkit.testing import RATES, Limit

        moderate = np.logspace(-3.0, 4.0, 29)

        def power_law(p: HerschelBulkleyParams, g: np.ndarray) -> np.ndarray:
            g = model_rate(g, p)
            return np.minimum(p.K * g ** (p.n - 1.0), p.mu_max)

        def bingham(p: HerschelBulkleyParams, g: np.ndarray) -> np.ndarray:
            g = model_rate(g, p)
            with np.errstate(under="ignore"):
                return np.minimum(p.K + p.tau_y * (1.0 - np.exp(-p.m * g)) / g, p.mu_max)

        def rest(p: HerschelBulkleyParams, g: np.ndarray) -> np.ndarray:
            power = p.mu_max if p.n < 1.0 else (p.K if p.n == 1.0 else 0.0)
            return np.full(g.shape, min(power + p.tau_y * p.m, p.mu_max))

        return [
            Limit("tau_y_zero_n_one_is_newtonian_K",
                  {"tau_y": 0.0, "n": 1.0, "K": 3.0, "mu_max": 1e6}, RATES, 3.0, rtol=1e-15),
            Limit("tau_y_zero_is_capped_power_law", {"tau_y": 0.0}, moderate, power_law,
                  rtol=1e-13),
            Limit("tau_y_zero_thickening_is_power_law", {"tau_y": 0.0, "n": 1.5}, moderate,
                  power_law, rtol=1e-13),
            Limit("n_one_is_papanastasiou_bingham", {"n": 1.0}, moderate, bingham,
                  rtol=1e-13),
            Limit("rest_value", {}, (0.0,), rest, rtol=1e-15, atol=1e-300),
            Limit("rest_value_thickening", {"n": 1.5}, (0.0,), rest, rtol=1e-15,
                  atol=1e-300),
        ]

"""Casson fluid, Papanastasiou-regularised: a yield-stress model for blood, muds and slurries.

Ideal Casson: sqrt(tau) = sqrt(tau_y) + sqrt(mu_c g) above the yield stress, so the apparent
viscosity mu = (sqrt(mu_c) + sqrt(tau_y / g))^2 is infinite at rest. The regularisation of
Papanastasiou's kind (Neofytou 2005) multiplies the yield part by 1 - exp(-sqrt(m g)):

    mu = (sqrt(mu_c) + sqrt(tau_y / g) (1 - exp(-sqrt(m g))))^2,

finite at g = 0, where sqrt(tau_y / g) (1 - exp(-sqrt(m g))) -> sqrt(tau_y m), so
mu(0) = (sqrt(mu_c) + sqrt(tau_y m))^2. Units: mu_c Pa s, tau_y Pa, m s, g 1/s.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from sphkit.api import Options, Rheology

#: below this sqrt(m g), (1 - exp(-s)) / s is evaluated by its series (no 0/0, no cancellation)
_SERIES = 1e-6


class CassonParams(Options):
    """Parameters of :class:`Casson`."""

    mu_c: float = Field(gt=0.0, allow_inf_nan=False, description="Casson viscosity, Pa s")
    tau_y: float = Field(ge=0.0, allow_inf_nan=False, description="yield stress, Pa")
    m: float = Field(100.0, gt=0.0, allow_inf_nan=False,
                     description="regularisation exponent m, s (large m: close to ideal Casson)")


class Casson(Rheology):
    """Papanastasiou-regularised Casson fluid, mu in Pa s of the shear rate g = sqrt(2 D:D)."""

    name = "casson"
    description = "Casson yield-stress fluid, Papanastasiou-regularised (mu_c, tau_y, m)"
    citation = ("Casson (1959), Rheology of Disperse Systems 84-104; Neofytou (2005), "
                "Adv. Eng. Softw. 36:408-414 (regularisation)")
    Options = CassonParams
    needs_strain_rate = True
    monotone: ClassVar[str] = "non_increasing"
    example_params: ClassVar[dict[str, Any]] = {"mu_c": 0.004, "tau_y": 0.01, "m": 100.0}

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: CassonParams) -> np.ndarray:
        g = np.abs(np.asarray(shear_rate, dtype=np.float64))
        s = np.sqrt(params.m * g)
        small = s < _SERIES
        s_safe = np.where(small, 1.0, s)
        # sqrt(tau_y / g) (1 - e^-s) = sqrt(tau_y m) (1 - e^-s) / s, with s = sqrt(m g)
        ratio = np.where(small, 1.0 - 0.5 * s, -np.expm1(-s_safe) / s_safe)
        yield_part = np.sqrt(params.tau_y * params.m) * ratio
        return (np.sqrt(params.mu_c) + yield_part) ** 2

    @classmethod
    def constant_viscosity(cls, params: CassonParams) -> float | None:
        """mu_c when there is no yield stress; else None (mu depends on the rate)."""
        return params.mu_c if params.tau_y == 0.0 else None

    @classmethod
    def max_viscosity(cls, params: CassonParams) -> float:
        """The rest viscosity (sqrt(mu_c) + sqrt(tau_y m))^2, Pa s."""
        return (np.sqrt(params.mu_c) + np.sqrt(params.tau_y * params.m)) ** 2

    @classmethod
    def limits(cls) -> list[Any]:
        """tau_y = 0 is Newtonian mu_c; large rates tend to the ideal Casson law."""
        from sphkit.testing import RATES, Limit

        def ideal(p: CassonParams, g: np.ndarray) -> np.ndarray:
            return (np.sqrt(p.mu_c) + np.sqrt(p.tau_y / g)) ** 2

        return [
            Limit("tau_y_zero_is_newtonian_mu_c", {"tau_y": 0.0}, RATES, "mu_c", rtol=1e-15),
            Limit("large_rate_is_ideal_casson", {}, (1e6, 1e9, 1e12), ideal, rtol=1e-12),
        ]

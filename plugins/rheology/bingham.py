"""Regularised Bingham plastic: yield stress tau_y and plastic viscosity mu_p.

The ideal Bingham law (no flow below tau_y, tau = tau_y + mu_p g above) has an infinite
apparent viscosity at rest; SPH needs a finite one. Two regularisations:

* ``papanastasiou`` (Papanastasiou 1987): mu = mu_p + tau_y (1 - exp(-m g)) / g, smooth, with
  the limit mu_p + tau_y m at g = 0; m (s) large is close to ideal Bingham.
* ``bi_viscosity`` (Beverly & Tanner 1992): mu = mu_max for g < gamma_c, mu_p + tau_y / g
  above, continuous at gamma_c = tau_y / (mu_max - mu_p); give mu_max or gamma_c.

g is the shear rate in the convention chosen by ``shear_rate`` (see docs/rheology.md); with
``shear_rate = "D_norm"`` gamma_c is a |D| value too.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from sphkit.api.plugins import Rheology
from sphkit_plugins.rheology._common import (
    ShearRateOptions,
    model_rate,
    non_negative,
    papanastasiou_factor,
    positive,
)


class BinghamParams(ShearRateOptions):
    """Parameters of :class:`Bingham`."""

    regularisation: Literal["papanastasiou", "bi_viscosity"] = Field(
        default="papanastasiou",
        description="how the rest viscosity is made finite: 'papanastasiou' (needs m) or "
                    "'bi_viscosity' (needs exactly one of mu_max, gamma_c)")
    mu_p: float = positive("plastic viscosity mu_p, Pa s")
    tau_y: float = non_negative("yield stress tau_y, Pa")
    m: float | None = Field(
        default=None, gt=0.0, allow_inf_nan=False,
        description="Papanastasiou stress-growth exponent m, s (papanastasiou only; mu at "
                    "rest is mu_p + tau_y m)")
    mu_max: float | None = Field(
        default=None, gt=0.0, allow_inf_nan=False,
        description="viscosity below the critical rate, Pa s (bi_viscosity only; > mu_p)")
    gamma_c: float | None = Field(
        default=None, gt=0.0, allow_inf_nan=False,
        description="critical shear rate gamma_c, 1/s (bi_viscosity only; instead of mu_max: "
                    "mu_max = mu_p + tau_y / gamma_c)")

    @model_validator(mode="after")
    def _regularisation_fields(self) -> BinghamParams:
        if self.regularisation == "papanastasiou":
            if self.m is None:
                raise ValueError("regularisation = 'papanastasiou' needs m (s), e.g. m = 100")
            extra = [f"{k} = {getattr(self, k)}" for k in ("mu_max", "gamma_c")
                     if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"{', '.join(extra)}: only used with regularisation = "
                                 "'bi_viscosity' (papanastasiou uses m)")
            return self
        if self.m is not None:
            raise ValueError(f"m = {self.m}: only used with regularisation = 'papanastasiou' "
                             "(bi_viscosity uses mu_max or gamma_c)")
        if (self.mu_max is None) == (self.gamma_c is None):
            given = (f"both mu_max = {self.mu_max} and gamma_c = {self.gamma_c}"
                     if self.mu_max is not None else "neither")
            raise ValueError("regularisation = 'bi_viscosity' needs exactly one of mu_max "
                             f"(Pa s) and gamma_c (1/s); got {given}")
        if self.mu_max is not None and not self.mu_max > self.mu_p:
            raise ValueError(f"mu_max ({self.mu_max} Pa s) must exceed mu_p "
                             f"({self.mu_p} Pa s)")
        return self

    @property
    def critical_rate(self) -> float:
        """Bi-viscosity switch rate gamma_c, 1/s (in the ``shear_rate`` convention)."""
        if self.gamma_c is not None:
            return self.gamma_c
        assert self.mu_max is not None
        return self.tau_y / (self.mu_max - self.mu_p)

    @property
    def rest_viscosity(self) -> float:
        """mu at shear rate 0 (the largest value), Pa s."""
        if self.regularisation == "papanastasiou":
            assert self.m is not None
            return self.mu_p + self.tau_y * self.m
        if self.mu_max is not None:
            return self.mu_max
        assert self.gamma_c is not None
        return self.mu_p + self.tau_y / self.gamma_c


class Bingham(Rheology):
    """Regularised Bingham plastic (Papanastasiou or bi-viscosity), mu in Pa s."""

    name = "bingham"
    description = "Bingham plastic, Papanastasiou or bi-viscosity regularised (mu_p, tau_y)"
    citation = ("Bingham (1922), Fluidity and Plasticity; Papanastasiou (1987), J. Rheol. "
                "31:385-404; Beverly & Tanner (1992), J. Rheol. 36:1317-1335 (bi-viscosity)")
    Options = BinghamParams
    needs_strain_rate = True
    monotone: ClassVar[str] = "non_increasing"
    example_params: ClassVar[dict[str, Any]] = {
        "mu_p": 1.0, "tau_y": 1000.0, "regularisation": "papanastasiou", "m": 100.0}

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: BinghamParams) -> np.ndarray:
        g = model_rate(shear_rate, params)
        if params.regularisation == "papanastasiou":
            assert params.m is not None
            return params.mu_p + params.tau_y * papanastasiou_factor(g, params.m)
        gc = params.critical_rate
        below = g < gc
        gs = np.where(below | (g == 0.0), 1.0, g)
        return np.where(below, params.rest_viscosity, params.mu_p + params.tau_y / gs)

    @classmethod
    def constant_viscosity(cls, params: BinghamParams) -> float | None:
        """mu_p without a yield stress (tau_y = 0, either regularisation); else None."""
        if params.tau_y == 0.0:
            return params.mu_p
        return None

    @classmethod
    def max_viscosity(cls, params: BinghamParams) -> float:
        """The rest viscosity: mu_p + tau_y m (Papanastasiou) or mu_max (bi-viscosity)."""
        return params.rest_viscosity

    @classmethod
    def limits(cls) -> list[Any]:
        """tau_y = 0 is Newtonian mu_p; large rates are plastic; rest gives max_viscosity."""
        from sphkit.testing import RATES, Limit

        def plastic(p: BinghamParams, g: np.ndarray) -> np.ndarray:
            return p.mu_p + p.tau_y / model_rate(g, p)

        def rest(p: BinghamParams, g: np.ndarray) -> np.ndarray:
            return np.full(g.shape, p.rest_viscosity)

        return [
            Limit("tau_y_zero_is_newtonian_mu_p", {"tau_y": 0.0}, RATES, "mu_p", rtol=1e-15),
            Limit("large_rate_is_plastic", {}, (1e6, 1e9, 1e12), plastic, rtol=1e-13),
            Limit("rest_gives_max_viscosity", {}, (0.0,), rest, rtol=1e-15),
        ]

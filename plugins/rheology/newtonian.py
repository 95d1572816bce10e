"""Newtonian fluid: constant dynamic viscosity, mu(shear rate) = mu."""

from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from sphkit.api.plugins import Options, Rheology


class NewtonianParams(Options):
    """Parameters of :class:`Newtonian`."""

    mu: float = Field(ge=0.0, allow_inf_nan=False,
                      description="dynamic viscosity, Pa s (0: inviscid)")


class Newtonian(Rheology):
    """mu(shear rate) = mu, Pa s. ``needs_strain_rate = False``: no strain-rate stage."""

    name = "newtonian"
    description = "constant viscosity"
    citation = "Newton (1687); Batchelor (1967), An Introduction to Fluid Dynamics"
    Options = NewtonianParams
    needs_strain_rate = False
    monotone: ClassVar[str] = "constant"
    #: water at 20 C (used by the conformance kit, sphkit.testing.rheology_checks)
    example_params: ClassVar[dict[str, Any]] = {"mu": 1e-3}

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: NewtonianParams) -> np.ndarray:
        return np.full(np.shape(shear_rate), params.mu, dtype=np.float64)

    @classmethod
    def max_viscosity(cls, params: NewtonianParams) -> float:
        """mu, Pa s (the viscosity is the same at every rate)."""
        return params.mu

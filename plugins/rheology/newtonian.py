"""Newtonian fluid: constant dynamic viscosity."""

import numpy as np
from pydantic import Field

from sphkit.interfaces import Options, Rheology


class NewtonianParams(Options):
    mu: float = Field(ge=0.0, allow_inf_nan=False,
                      description="dynamic viscosity, Pa s (0: inviscid)")


class Newtonian(Rheology):
    """mu(shear rate) = mu."""

    name = "newtonian"
    description = "constant viscosity"
    citation = "Newton (1687); Batchelor (1967), An Introduction to Fluid Dynamics"
    Options = NewtonianParams
    needs_strain_rate = False

    @classmethod
    def viscosity(cls, shear_rate: np.ndarray, params: NewtonianParams) -> np.ndarray:
        return np.full(np.shape(shear_rate), params.mu, dtype=np.float64)

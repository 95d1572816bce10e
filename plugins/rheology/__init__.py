"""Built-in rheology models: apparent viscosity (Pa s) as a function of the shear rate.

Each is registered through the same entry point and hook as a third-party plugin; see
docs/rheology.md for the formulas, parameters and the shear-rate convention.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sphkit.api.hooks import hookimpl
from sphkit_plugins.rheology.bingham import Bingham
from sphkit_plugins.rheology.carreau_yasuda import CarreauYasuda
from sphkit_plugins.rheology.cross import Cross
from sphkit_plugins.rheology.herschel_bulkley import HerschelBulkley
from sphkit_plugins.rheology.newtonian import Newtonian
from sphkit_plugins.rheology.power_law import PowerLaw

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.hooks import PluginRegistry as Registry

BUILTIN_RHEOLOGIES = (Newtonian, CarreauYasuda, Cross, Bingham, HerschelBulkley, PowerLaw)


@hookimpl
def sphkit_register(registry: Registry) -> None:
    """Add the built-in rheologies to ``registry``."""
    for cls in BUILTIN_RHEOLOGIES:
        registry.add(cls)

"""Built-in rheology models: apparent viscosity as a function of the shear rate."""

from sphkit.hookspecs import hookimpl
from sphkit_plugins.rheology.newtonian import Newtonian


@hookimpl
def sphkit_register_rheologies(registry):
    registry.add(Newtonian)

"""Built-in time integration schemes."""

from sphkit.hookspecs import hookimpl
from sphkit_plugins.schemes.wcsph import WCSPH


@hookimpl
def sphkit_register_schemes(registry):
    registry.add(WCSPH)

"""Built-in time integration schemes."""

from sphkit.hookspecs import hookimpl
from sphkit_plugins.schemes.isph_three_step import ISPHThreeStep
from sphkit_plugins.schemes.wcsph import WCSPH


@hookimpl
def sphkit_register_schemes(registry):
    registry.add(WCSPH)
    registry.add(ISPHThreeStep)

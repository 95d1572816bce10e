"""Built-in time integration schemes."""

from sphkit.api.hooks import hookimpl
from sphkit_plugins.schemes.isph_three_step import ISPHThreeStep
from sphkit_plugins.schemes.wcsph import WCSPH


@hookimpl
def sphkit_register(registry):
    registry.add(WCSPH)
    registry.add(ISPHThreeStep)

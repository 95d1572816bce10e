"""Built-in rigid bodies."""

from sphkit.api.hooks import hookimpl
from sphkit_plugins.bodies.incline_slide import InclineSlide
from sphkit_plugins.bodies.prescribed import Prescribed


@hookimpl
def sphkit_register(registry):
    registry.add(Prescribed)
    registry.add(InclineSlide)

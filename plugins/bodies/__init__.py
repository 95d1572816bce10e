"""Built-in rigid bodies."""

from sphkit.hookspecs import hookimpl
from sphkit_plugins.bodies.incline_slide import InclineSlide
from sphkit_plugins.bodies.prescribed import Prescribed


@hookimpl
def sphkit_register_bodies(registry):
    registry.add(Prescribed)
    registry.add(InclineSlide)

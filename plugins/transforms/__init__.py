"""Built-in transforms: map a case's probe series into a reference's variables."""

from sphkit.api.hooks import hookimpl
from sphkit_plugins.transforms.dam_break_front import DamBreakFront


@hookimpl
def sphkit_register(registry):
    registry.add(DamBreakFront)

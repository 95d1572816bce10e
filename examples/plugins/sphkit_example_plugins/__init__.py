"""A reference sphkit plugin package: one plugin of four kinds, registered through the
``sphkit`` entry-point group exactly as the built-ins are.

* rheology ``casson`` (:mod:`.casson`): a regularised yield-stress fluid;
* kernel ``quintic_spline`` (:mod:`.quintic`);
* scene ``sloshing_tank`` (:mod:`.sloshing`): first-mode sloshing against linear theory;
* scheme ``edac`` (:mod:`.edac`): entropically damped artificial compressibility, built from
  the shared terms of :mod:`sphkit.sph.terms`.
"""

from sphkit.api import hookimpl
from sphkit_example_plugins.casson import Casson
from sphkit_example_plugins.edac import EDAC
from sphkit_example_plugins.quintic import QuinticSpline
from sphkit_example_plugins.sloshing import SloshingTank

PLUGINS = (Casson, QuinticSpline, SloshingTank, EDAC)


@hookimpl
def sphkit_register(registry):
    """Add this package's plugins to sphkit's registry."""
    for cls in PLUGINS:
        registry.add(cls)

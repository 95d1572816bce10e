"""Built-in wall treatments."""

from sphkit.hookspecs import hookimpl
from sphkit_plugins.boundaries.dummy_particles import DummyParticles
from sphkit_plugins.boundaries.dynamic import DynamicBoundary


@hookimpl
def sphkit_register_boundaries(registry):
    registry.add(DummyParticles)
    registry.add(DynamicBoundary)

"""Built-in wall treatments."""

from sphkit.api.hooks import hookimpl
from sphkit_plugins.boundaries.dummy_particles import DummyParticles
from sphkit_plugins.boundaries.dynamic import DynamicBoundary


@hookimpl
def sphkit_register(registry):
    registry.add(DummyParticles)
    registry.add(DynamicBoundary)

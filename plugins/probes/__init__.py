"""Built-in probe plugins for ``[[probes]]`` tables: point, line, elevation, wall_force."""

from sphkit.api.hooks import hookimpl
from sphkit_plugins.probes.elevation import ElevationProbe
from sphkit_plugins.probes.line import LineProbe
from sphkit_plugins.probes.point import PointProbe
from sphkit_plugins.probes.wall_force import WallForceProbe


@hookimpl
def sphkit_register(registry):
    for cls in (PointProbe, LineProbe, ElevationProbe, WallForceProbe):
        registry.add(cls)

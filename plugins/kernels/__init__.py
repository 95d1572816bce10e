"""Built-in smoothing kernels."""

from sphkit.api.hooks import hookimpl
from sphkit_plugins.kernels.cubic_spline import CubicSpline
from sphkit_plugins.kernels.wendland_c2 import WendlandC2


@hookimpl
def sphkit_register(registry):
    registry.add(CubicSpline)
    registry.add(WendlandC2)

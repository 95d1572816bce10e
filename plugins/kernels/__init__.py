"""Built-in smoothing kernels."""

from sphkit.hookspecs import hookimpl
from sphkit_plugins.kernels.cubic_spline import CubicSpline
from sphkit_plugins.kernels.wendland_c2 import WendlandC2


@hookimpl
def sphkit_register_kernels(registry):
    registry.add(CubicSpline)
    registry.add(WendlandC2)

"""Cubic B-spline (M4) kernel, support 2h (Liu & Liu 2003; reference paper eq. 10)."""

import math

from sphkit.interfaces import Kernel
from sphkit.jit import jit


@jit
def _f(q):
    if q < 1.0:
        return (2.0 - q) ** 3 - 4.0 * (1.0 - q) ** 3
    if q < 2.0:
        return (2.0 - q) ** 3
    return 0.0


@jit
def _df(q):
    if q < 1.0:
        return -3.0 * (2.0 - q) ** 2 + 12.0 * (1.0 - q) ** 2
    if q < 2.0:
        return -3.0 * (2.0 - q) ** 2
    return 0.0


class CubicSpline(Kernel):
    """W = 5 / (14 pi h^2) [(2 - q)^3 - 4 (1 - q)^3] for q < 1, 5/(14 pi h^2) (2 - q)^3 for
    1 <= q < 2, with q = r / h."""

    name = "cubic_spline"
    description = "cubic B-spline (M4), support 2h"
    citation = "Liu & Liu (2003), Smoothed Particle Hydrodynamics, World Scientific"
    support = 2.0
    sigma2d = 5.0 / (14.0 * math.pi)
    f = _f
    df = _df

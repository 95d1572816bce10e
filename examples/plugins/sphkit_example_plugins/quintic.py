"""The quintic spline kernel of Morris, Fox & Zhu (1997), support 3h."""

import math

from sphkit.api import Kernel
from sphkit.sph.jit import jit


@jit
def _f(q):
    # each piece clipped at 0 instead of branching on q (the core's loops are faster so)
    a = max(3.0 - q, 0.0)
    b = max(2.0 - q, 0.0)
    c = max(1.0 - q, 0.0)
    a2, b2, c2 = a * a, b * b, c * c
    return a2 * a2 * a - 6.0 * b2 * b2 * b + 15.0 * c2 * c2 * c


@jit
def _df(q):
    a = max(3.0 - q, 0.0)
    b = max(2.0 - q, 0.0)
    c = max(1.0 - q, 0.0)
    return -5.0 * a * a * a * a + 30.0 * b * b * b * b - 75.0 * c * c * c * c


class QuinticSpline(Kernel):
    """W = 7 / (478 pi h^2) [(3-q)^5 - 6 (2-q)^5 + 15 (1-q)^5], each term only where positive."""

    name = "quintic_spline"
    description = "quintic spline, support 3h (smoother, costlier than the cubic)"
    citation = "Morris, Fox & Zhu (1997), J. Comput. Phys. 136:214-226"
    support = 3.0
    sigma2d = 7.0 / (478.0 * math.pi)
    f = _f
    df = _df

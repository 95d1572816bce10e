"""Wendland C2 kernel in 2D, support 2h (Wendland 1995; Dehnen & Aly 2012)."""

import math

from sphkit.api.plugins import Kernel
from sphkit.sph.jit import jit

# branch-free (max(., 0) instead of a test on q < 2), as the cubic spline and for its reason


@jit
def _f(q):
    t = max(1.0 - 0.5 * q, 0.0)
    return t * t * t * t * (2.0 * q + 1.0)


@jit
def _df(q):
    t = max(1.0 - 0.5 * q, 0.0)
    return -5.0 * q * t * t * t


class WendlandC2(Kernel):
    """W = 7 / (4 pi h^2) (1 - q/2)^4 (2 q + 1) for q < 2, q = r / h."""

    name = "wendland_c2"
    description = "Wendland C2, support 2h; no pairing instability"
    citation = "Wendland (1995), Adv. Comput. Math. 4:389-396"
    support = 2.0
    sigma2d = 7.0 / (4.0 * math.pi)
    f = _f
    df = _df

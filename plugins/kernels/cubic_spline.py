"""Cubic B-spline (M4) kernel, support 2h (Liu & Liu 2003; reference paper eq. 10)."""

import math

from sphkit.api.plugins import Kernel
from sphkit.sph.jit import jit

# Branch-free: (2 - q)^3 - 4 (1 - q)^3 below q = 1, (2 - q)^3 up to 2, then 0, written with
# max(., 0). In a pair loop that also tests r < support the branchy form was 1.3 times
# slower (benchmarks/bench_pair_loops.py: 2.55 against 1.93 ms); without that test the two
# forms cost the same.


@jit
def _f(q):
    a = max(2.0 - q, 0.0)
    b = max(1.0 - q, 0.0)
    return a * a * a - 4.0 * b * b * b


@jit
def _df(q):
    a = max(2.0 - q, 0.0)
    b = max(1.0 - q, 0.0)
    return -3.0 * a * a + 12.0 * b * b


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

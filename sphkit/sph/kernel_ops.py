"""Generic SPH pair loops, specialised per kernel by a memoised closure factory.

A kernel plugin supplies jitted scalar shape functions ``f(q)`` and ``df(q)``; the factory
closes over them so numba inlines them into each loop (no function passed at run time, and
numba's cache keys the closure by its captured values). Every loop is in gather form: the
iteration for particle i writes only row i, so ``prange`` is race-free.

Conventions: r_ab = r_a - r_b, grad_a W_ab = dW/dr(r) * r_ab / r, pairs from
:class:`sphkit.sph.neighbors.NeighborList` (``start``, ``index``), periods ``px, py`` (0: none).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from sphkit.api.plugins import Kernel
from sphkit.sph import terms
from sphkit.sph.jit import jit, prange
from sphkit.sph.neighbors import min_image
from sphkit.sph.terms import pair_geometry


class KernelOps(NamedTuple):
    """Jitted W(r, h) and dW/dr(r, h) of one kernel, its support in units of h, and
    ``pair(pos, a, b, px, py, h)``: the neighbour walk's first line (see :func:`kernel_ops`)."""

    w: object
    dwdr: object
    support: float
    pair: object


def _inlinable(fn):
    """The plain Python function behind ``fn`` (a numba dispatcher or a function),
    registered so that jitted code can call it.

    Loops capture these in closures instead of dispatchers: numba keys its on-disk cache of a
    closure by pickling the captured values, and a dispatcher pickles with a per-process id,
    so closures over dispatchers recompiled in every new process (~5 s per scheme).
    """
    return register_jitable(getattr(fn, "py_func", fn))


@functools.cache
def kernel_ops(kernel: type[Kernel]) -> KernelOps:
    """W and dW/dr for a kernel class (memoised per class); callable from Python and from
    jitted loops, which inline them."""
    f, df, sigma = _inlinable(kernel.f), _inlinable(kernel.df), float(kernel.sigma2d)

    @register_jitable
    def w(r, h):
        return sigma / (h * h) * f(r / h)

    @register_jitable
    def dwdr(r, h):
        return sigma / (h * h * h) * df(r / h)

    support = float(kernel.support)

    @register_jitable
    def pair(pos, a, b, px, py, h):
        # (dx, dy, r2, fr) of r_ab (shortest image) with fr = dW/dr / r (m^-4 in 2D), so
        # grad_a W_ab = fr (dx, dy); fr = 0 outside the support and for a = b (r = 0),
        # which a loop skips with `if fr == 0.0: continue`
        dx, dy, r2 = pair_geometry(pos, a, b, px, py)
        if r2 >= (support * h) ** 2 or r2 == 0.0:
            return dx, dy, r2, 0.0
        r = math.sqrt(r2)
        return dx, dy, r2, dwdr(r, h) / r

    return KernelOps(w, dwdr, support, pair)


@functools.cache
def summation_loops(kernel: type[Kernel]):
    """``(shepard_sum, density_sum)`` loops: sum_b W_ab (with self) and sum_b m_b W_ab."""
    ops = kernel_ops(kernel)
    w = ops.w
    support = ops.support

    @jit(parallel=True)
    def density_sum(pos, m, start, index, h, px, py, out):
        rc = support * h
        w0 = w(0.0, h)
        for i in prange(pos.shape[0]):
            acc = m[i] * w0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx = min_image(pos[i, 0] - pos[j, 0], px)
                dy = min_image(pos[i, 1] - pos[j, 1], py)
                r = math.sqrt(dx * dx + dy * dy)
                if r < rc:
                    acc += m[j] * w(r, h)
            out[i] = acc

    return density_sum


#: the strain-rate gradients :func:`velocity_gradient_loop` builds: the plain SPH sum, the sum
#: corrected by the renormalisation matrix over every neighbour (walls with the velocity the
#: boundary gives them), or corrected over the fluid neighbours only (walls left out)
GRADIENT_FORMS = ("standard", "renormalised", "renormalised_fluid")


@functools.cache
def velocity_gradient_loop(kernel: type[Kernel], form: str = "standard"):
    """Velocity gradient (eqs. 19-20) and the shear rate sqrt(2 D:D) per particle.

    ``form = "standard"``: (grad u)_a = sum_b (m_b / rho_b) (u_b - u_a) (x) grad_a W_ab, for
    rows in ``rows``; fluid neighbours contribute ``vel``, other particles ``vwall`` (walls:
    the velocity the boundary plugin extrapolates for viscous terms). On a lattice this sum
    overestimates a uniform shear by a factor that does not vanish as dx -> 0 at fixed h / dx
    (1.0105 for the cubic spline at h = 1.3 dx).

    ``form = "renormalised"``: the same sum times L_a^-1, L_a = sum_b V_b (r_b - r_a) (x)
    grad_a W_ab over the same neighbours (Bonet & Lok 1999,
    :func:`sphkit.sph.terms.inverse_renormalisation`), exact for a linear velocity on any
    arrangement whose walls carry the linear field. ``"renormalised_fluid"``: both sums over
    fluid neighbours only, a one-sided gradient exact for a linear velocity of the fluid
    whatever the walls carry (near a wall the support is truncated and L corrects for it).
    Where L is near singular the gradient is left uncorrected.

    Writes ``grad[a] = [du/dx, du/dy, dv/dx, dv/dy]`` (1/s) and ``shear[a]`` = sqrt(2 D:D)
    (1/s), which is du/dy in simple shear; the reference paper's |D| = sqrt(D:D) is
    shear / sqrt(2).
    """
    if form not in GRADIENT_FORMS:
        raise ValueError(f"velocity gradient form {form!r}: one of {GRADIENT_FORMS}")
    ops = kernel_ops(kernel)
    dwdr = ops.dwdr
    support = ops.support
    corrected = form != "standard"
    walls = form != "renormalised_fluid"
    inverse = terms.inverse_renormalisation

    @jit(parallel=True)
    def velocity_gradient(rows, pos, vel, vwall, kind, rho, m, start, index, h, px, py, grad,
                          shear):
        rc = support * h
        for t in prange(rows.shape[0]):
            i = rows[t]
            g0 = 0.0
            g1 = 0.0
            g2 = 0.0
            g3 = 0.0
            l00 = 0.0
            l01 = 0.0
            l11 = 0.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                if not walls and kind[j] != 0:
                    continue
                dx = min_image(pos[i, 0] - pos[j, 0], px)
                dy = min_image(pos[i, 1] - pos[j, 1], py)
                r = math.sqrt(dx * dx + dy * dy)
                if r < rc and r > 0.0:
                    fw = m[j] / rho[j] * dwdr(r, h) / r
                    if kind[j] == 0:
                        du = vel[j, 0] - vel[i, 0]
                        dv = vel[j, 1] - vel[i, 1]
                    else:
                        du = vwall[j, 0] - vel[i, 0]
                        dv = vwall[j, 1] - vel[i, 1]
                    g0 += fw * du * dx
                    g1 += fw * du * dy
                    g2 += fw * dv * dx
                    g3 += fw * dv * dy
                    # L = sum V (r_b - r_a) (x) grad_a W_ab, symmetric (grad W || r_ab)
                    l00 -= fw * dx * dx
                    l01 -= fw * dx * dy
                    l11 -= fw * dy * dy
            if corrected:
                # (grad u) L^-1 row by row; L^-1 is symmetric
                i00, i01, i10, i11 = inverse(l00, l01, l01, l11)
                g0, g1 = g0 * i00 + g1 * i10, g0 * i01 + g1 * i11
                g2, g3 = g2 * i00 + g3 * i10, g2 * i01 + g3 * i11
            grad[i, 0] = g0
            grad[i, 1] = g1
            grad[i, 2] = g2
            grad[i, 3] = g3
            d01 = 0.5 * (g1 + g2)
            shear[i] = math.sqrt(2.0 * (g0 * g0 + g3 * g3 + 2.0 * d01 * d01))

    return velocity_gradient


def particle_volume(m: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """m / rho, m^3 per m (2D: m^2)."""
    return m / rho

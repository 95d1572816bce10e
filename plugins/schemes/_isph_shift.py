"""Particle shifting for isph_three_step (Lind et al. 2012), with the velocity carried to the
shifted position by a first-order Taylor expansion.

Without shifting, the particles of a projection scheme gather along the stretching lines of
a vortex flow (the Taylor-Green stagnation lines) until holes open and the pressure solve
fails; Lind et al. move each particle down the gradient of the particle concentration,

    dr_a = -D grad C_a,   D = A h |u_a| dt,
    grad C_a = sum_b V_b (1 + R (W_ab / W(dx))^n) grad_a W_ab,

R = 0.2, n = 4 (their eq. 16 with the tensile-correction term), and correct the velocity of
the particle to its new position, u_a <- u_a + (dr_a . grad) u_a, with the renormalised
gradient grad u_a = sum_b V_b (u_b - u_a) (x) grad_a W_ab L_a^-1,
L_a = sum_b V_b (r_b - r_a) (x) grad_a W_ab (Bonet & Lok 1999). Without the correction
the shifted particle keeps the velocity of the place it left, a diffusion of the velocity
field: it doubled the Taylor-Green kinetic-energy error at dx = L/25 (7.0% against 3.4%
after two decay times, Re 100, measured before the diffusivity cap of the scheme).

The loop is in gather form (iteration a writes only row a) over the Verlet pair list.
"""

import functools
import math

from sphkit.sph import terms
from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops


@functools.cache
def shift_loop(kernel):
    """``shift(rows, pos, vel, rho, m, start, index, h, px, py, dx, coef, dt, dmax, cap, dr,
    du)``: for a in ``rows`` the shift dr_a = -D grad C_a, D = min(A h |u_a| dt, ``dmax``)
    (m^2; A = ``coef``), capped at ``cap`` m, and the
    velocity change du_a = (dr_a . grad) u_a (m/s) that carries u to the new position.
    Neighbours of every kind count in grad C (walls fill the support like fluid) and in the
    velocity gradient with their own velocity. Writes rows t of ``dr`` and ``du`` (one row
    per entry of ``rows``)."""
    ops = kernel_ops(kernel)
    w = ops.w
    dwdr = ops.dwdr
    support = ops.support
    pair, weight = terms.pair_geometry, terms.shifting_weight  # closure cells: cache keys

    @jit(parallel=True)
    def shift(rows, pos, vel, rho, m, start, index, h, px, py, dx, coef, dt, dmax, cap, dr,
              du):
        rc2 = (support * h) ** 2
        wdx = w(dx, h)
        for t in prange(rows.shape[0]):
            i = rows[t]
            gx = 0.0
            gy = 0.0
            # velocity gradient G (sum V du (x) grad W) and renormalisation matrix L
            g00 = 0.0
            g01 = 0.0
            g10 = 0.0
            g11 = 0.0
            l00 = 0.0
            l01 = 0.0
            l10 = 0.0
            l11 = 0.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                rx, ry, r2 = pair(pos, i, j, px, py)
                if r2 >= rc2 or r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                v = m[j] / rho[j]
                fr = dwdr(r, h) / r  # grad_a W = fr (r_a - r_b)
                f = v * weight(w(r, h), wdx) * fr
                gx += f * rx
                gy += f * ry
                ux = vel[j, 0] - vel[i, 0]
                uy = vel[j, 1] - vel[i, 1]
                wx = v * fr * rx
                wy = v * fr * ry
                g00 += ux * wx
                g01 += ux * wy
                g10 += uy * wx
                g11 += uy * wy
                l00 -= rx * wx
                l01 -= rx * wy
                l10 -= ry * wx
                l11 -= ry * wy
            speed = math.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1])
            d = min(coef * h * speed * dt, dmax)
            sx = -d * gx
            sy = -d * gy
            size = math.sqrt(sx * sx + sy * sy)
            if size > cap:
                sx *= cap / size
                sy *= cap / size
            dr[t, 0] = sx
            dr[t, 1] = sy
            # J = G L^-1 (the identity L where the support is too thin to invert it)
            det = l00 * l11 - l01 * l10
            tr = l00 + l11
            if det > 0.0625 * tr * tr:
                i00 = l11 / det
                i01 = -l01 / det
                i10 = -l10 / det
                i11 = l00 / det
                j00 = g00 * i00 + g01 * i10
                j01 = g00 * i01 + g01 * i11
                j10 = g10 * i00 + g11 * i10
                j11 = g10 * i01 + g11 * i11
            else:
                j00 = g00
                j01 = g01
                j10 = g10
                j11 = g11
            du[t, 0] = j00 * sx + j01 * sy
            du[t, 1] = j10 * sx + j11 * sy

    return shift

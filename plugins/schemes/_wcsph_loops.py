"""Jitted loops of the weakly-compressible scheme (arrays and scalars only).

``force_loop`` is built per kernel and per combination of terms, so a term that a scene
does not need is not in the compiled loop at all.
"""

import functools
import math

import numpy as np

from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops
from sphkit.sph.neighbors import min_image


@functools.cache
def force_loop(kernel, viscous, artificial, delta_sph, wall_continuity):
    """Continuity, pressure gradient, gravity and the optional terms in one pass.

    drho_a/dt = rho_a sum_b V_b u_ab . grad_a W_ab  [+ delta-SPH (Molteni & Colagrossi 2009),
                between fluid particles of the same material only: across an interface the
                density jump is physical and must not diffuse]
    du_a/dt = -sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2 [+ Pi_ab]) grad_a W_ab + g
              [+ sum_b 4 m_b (mu_a + mu_b) r_ab . grad_a W_ab u_ab
                 / ((rho_a + rho_b)^2 (r_ab^2 + eta^2))]   (eq. 21, Shao & Lo 2003)
    Walls take mu_b = mu_a and their extrapolated velocity ``vwall`` in the viscous term.
    """
    ops = kernel_ops(kernel)
    dwdr = ops.dwdr
    support = ops.support

    @jit(parallel=True)
    def forces(pos, vel, vwall, rho, p, m, mu, kind, material, start, index, h, px, py, eta2,
               alpha, c0, delta, gx, gy, acc, drho):
        rc = support * h
        n = pos.shape[0]
        # per-particle quotients once, not once per pair
        vol = np.empty(n)
        prho2 = np.empty(n)
        for i in prange(n):
            vol[i] = m[i] / rho[i]
            prho2[i] = p[i] / (rho[i] * rho[i])
        for i in prange(n):
            ki = kind[i]
            acc[i, 0] = 0.0
            acc[i, 1] = 0.0
            drho[i] = 0.0
            if ki != 0 and not (wall_continuity and ki == 1):
                continue
            ax = 0.0
            ay = 0.0
            dr = 0.0
            rhoi = rho[i]
            pri = prho2[i]
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx = min_image(pos[i, 0] - pos[j, 0], px)
                dy = min_image(pos[i, 1] - pos[j, 1], py)
                r2 = dx * dx + dy * dy
                if r2 >= rc * rc or r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                fr = dwdr(r, h) / r
                gwx = fr * dx
                gwy = fr * dy
                uxij = vel[i, 0] - vel[j, 0]
                uyij = vel[i, 1] - vel[j, 1]
                rhoj = rho[j]
                volj = vol[j]
                dr += volj * (uxij * gwx + uyij * gwy)
                if delta_sph and ki == 0 and kind[j] == 0 and material[j] == material[i]:
                    dr += delta * h * c0 * 2.0 * (rhoj - rhoi) * (-fr) * volj / rhoi
                if ki != 0:
                    continue
                coef = pri + prho2[j]
                if artificial:
                    vr = uxij * dx + uyij * dy
                    if vr < 0.0:
                        mu_ab = h * vr / (r2 + eta2)
                        coef -= alpha * c0 * mu_ab / (0.5 * (rhoi + rhoj))
                ax -= m[j] * coef * gwx
                ay -= m[j] * coef * gwy
                if viscous:
                    if kind[j] == 0:
                        vjx = vel[j, 0]
                        vjy = vel[j, 1]
                        muj = mu[j]
                    else:
                        vjx = vwall[j, 0]
                        vjy = vwall[j, 1]
                        muj = mu[i]
                    rs = rhoi + rhoj
                    f = 4.0 * m[j] * (mu[i] + muj) * fr * r2 / (rs * rs * (r2 + eta2))
                    ax += f * (vel[i, 0] - vjx)
                    ay += f * (vel[i, 1] - vjy)
            if ki == 0:
                acc[i, 0] = ax + gx
                acc[i, 1] = ay + gy
            drho[i] = rhoi * dr

    return forces


@jit(parallel=True)
def tait_pressure(rho, p, material, kind, rho0, B, gamma, pb, wall_continuity):
    """p = B ((rho / rho0)^gamma - 1) + pb for fluid (and walls integrated by continuity)."""
    seven = gamma == 7.0
    for i in prange(rho.shape[0]):
        if kind[i] == 0 or (wall_continuity and kind[i] == 1):
            k = material[i]
            x = rho[i] / rho0[k]
            if seven:
                x2 = x * x
                xg = x2 * x2 * x2 * x
            else:
                xg = x**gamma
            p[i] = B[k] * (xg - 1.0) + pb


@jit(parallel=True)
def tait_density(rows, rho, p, material, rho0, B, gamma, pb):
    """Inverse of the Tait equation for the given rows (walls with extrapolated pressure)."""
    for t in prange(rows.shape[0]):
        i = rows[t]
        k = material[i]
        base = (p[i] - pb) / B[k] + 1.0
        if base < 0.01:
            base = 0.01
        rho[i] = rho0[k] * base ** (1.0 / gamma)


@functools.cache
def shift_gradient_loop(kernel):
    """Concentration gradient for particle shifting (Lind et al. 2012, eq. 16):
    grad C_a = sum_b V_b (1 + R (W_ab / W(dx))^n) grad_a W_ab, R = 0.2, n = 4, for fluid
    rows; neighbours of every kind count."""
    ops = kernel_ops(kernel)
    w = ops.w
    dwdr = ops.dwdr
    support = ops.support

    @jit(parallel=True)
    def shift_gradient(rows, pos, rho, m, start, index, h, px, py, dx, out):
        rc = support * h
        wdx = w(dx, h)
        for t in prange(rows.shape[0]):
            i = rows[t]
            gx = 0.0
            gy = 0.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                ddx = min_image(pos[i, 0] - pos[j, 0], px)
                ddy = min_image(pos[i, 1] - pos[j, 1], py)
                r = math.sqrt(ddx * ddx + ddy * ddy)
                if r >= rc or r == 0.0:
                    continue
                q = w(r, h) / wdx
                f = m[j] / rho[j] * (1.0 + 0.2 * q * q * q * q) * dwdr(r, h) / r
                gx += f * ddx
                gy += f * ddy
            out[t, 0] = gx
            out[t, 1] = gy

    return shift_gradient


@jit
def max_speed_and_acceleration(vel, acc, kind):
    """(max |u|, max |a|) over fluid particles, one pass."""
    v2 = 0.0
    a2 = 0.0
    for i in range(vel.shape[0]):
        if kind[i] == 0:
            s = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
            t = acc[i, 0] * acc[i, 0] + acc[i, 1] * acc[i, 1]
            if s > v2:
                v2 = s
            if t > a2:
                a2 = t
    return math.sqrt(v2), math.sqrt(a2)

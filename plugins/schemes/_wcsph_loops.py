"""Jitted loops of the weakly-compressible scheme (arrays and scalars only).

``force_loop`` is built per kernel and per combination of terms, so a term that a scene
does not need is not in the compiled loop at all. The formulas are those of
:mod:`sphkit.sph.terms`, inlined; each factory captures the terms it uses as local names, so
numba's cache of a loop follows their code (see the note at the top of terms).
"""

import functools
import math

import numpy as np

from sphkit.sph import terms
from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops

#: the pressure and viscous terms of the wcsph momentum equation (the mass forms, REFERENCE.md
#: (12) and (21)); the body stage sums their reaction (``WCSPH.body_terms``)
MOMENTUM_TERMS = terms.MASS_FORMS


@functools.cache
def force_loop(kernel, viscous, artificial, delta_sph, wall_continuity,
               momentum=MOMENTUM_TERMS, corrected=False, normalised=False,
               artificial_walls=True):
    """Continuity, pressure gradient, gravity and the optional terms in one pass, with the
    pressure and viscous terms ``momentum`` (:class:`sphkit.sph.terms.MomentumTerms`; by
    default the mass forms written here):

    drho_a/dt = rho_a sum_b V_b u_ab . grad_a W_ab  [+ delta-SPH (Molteni & Colagrossi 2009),
                between fluid particles of the same material only: across an interface the
                density jump is physical and must not diffuse]
    du_a/dt = -sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2 [+ Pi_ab]) grad_a W_ab + g
              [+ sum_b 4 m_b (mu_a + mu_b) r_ab . grad_a W_ab u_ab
                 / ((rho_a + rho_b)^2 (r_ab^2 + eta^2))]   (eq. 21, Shao & Lo 2003)
    Walls take mu_b = mu_a and their extrapolated velocity ``vwall`` in the viscous term.

    ``corrected``: the kernel-gradient correction of Bonet & Lok (1999) with the inverse
    renormalisation matrices ``kinv`` (n, 4) of :func:`renormalisation_loop`: the continuity
    term takes L_a^-1 grad_a W_ab (the divergence of a linear velocity field exact on any
    arrangement) and the pressure (and artificial viscosity) term the pair average
    (L_a^-1 + L_b^-1) grad_a W_ab / 2, antisymmetric in a, b so that momentum is still
    conserved pairwise. ``normalised``: the viscous term of a pair is divided by the mean
    (n_a + n_b) / 2 of the Laplacian moments ``lnorm`` of :func:`renormalisation_loop`
    (n_a alone for a wall neighbour), :func:`sphkit.sph.terms.laplacian_moment`.
    ``artificial_walls``: Pi_ab also between a fluid particle and wall or body particles
    (their stored velocity); False: between fluid particles only.
    """
    pair = kernel_ops(kernel).pair
    continuity = terms.continuity
    diffusion = terms.density_diffusion
    artificial_term = terms.artificial_viscosity
    quotient = momentum.quotient
    pressure_q = momentum.pressure_q
    viscous_term = momentum.viscous
    renormalised = terms.renormalised_gradient

    @jit(parallel=True)
    def forces(pos, vel, vwall, rho, p, m, mu, kind, material, start, index, h, px, py, eta2,
               alpha, c0, delta, gx, gy, acc, drho, kinv, lnorm):
        n = pos.shape[0]
        # per-particle volumes and pressure quotients once, not once per pair
        vol = np.empty(n)
        q = np.empty(n)
        for i in prange(n):
            vol[i] = m[i] / rho[i]
            q[i] = quotient(p[i], rho[i])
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
            qi = q[i]
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx, dy, r2, fr = pair(pos, i, j, px, py, h)
                if fr == 0.0:
                    continue
                gwx = fr * dx
                gwy = fr * dy
                uxij = vel[i, 0] - vel[j, 0]
                uyij = vel[i, 1] - vel[j, 1]
                rhoj = rho[j]
                volj = vol[j]
                if corrected:
                    cix, ciy = renormalised(kinv[i, 0], kinv[i, 1], kinv[i, 2], kinv[i, 3],
                                            gwx, gwy)
                    cjx, cjy = renormalised(kinv[j, 0], kinv[j, 1], kinv[j, 2], kinv[j, 3],
                                            gwx, gwy)
                    dr += continuity(volj, uxij, uyij, cix, ciy)
                    pgx = 0.5 * (cix + cjx)
                    pgy = 0.5 * (ciy + cjy)
                else:
                    dr += continuity(volj, uxij, uyij, gwx, gwy)
                    pgx = gwx
                    pgy = gwy
                if delta_sph and ki == 0 and kind[j] == 0 and material[j] == material[i]:
                    dr += diffusion(volj, rhoi, rhoj, fr, h, c0, delta)
                if ki != 0:
                    continue
                coef = pressure_q(m[j], rhoi, rhoj, qi, q[j])
                if artificial and (artificial_walls or kind[j] == 0):
                    coef += artificial_term(m[j], rhoi, rhoj, uxij * dx + uyij * dy, r2, h,
                                            alpha, c0, eta2)
                ax -= coef * pgx
                ay -= coef * pgy
                if viscous:
                    if kind[j] == 0:
                        vjx = vel[j, 0]
                        vjy = vel[j, 1]
                        muj = mu[j]
                    else:
                        vjx = vwall[j, 0]
                        vjy = vwall[j, 1]
                        muj = mu[i]
                    f = viscous_term(m[j], rhoi, rhoj, mu[i], muj, fr * r2, r2, eta2)
                    if normalised:
                        if kind[j] == 0:
                            f *= 2.0 / (lnorm[i] + lnorm[j])
                        else:
                            f /= lnorm[i]
                    ax += f * (vel[i, 0] - vjx)
                    ay += f * (vel[i, 1] - vjy)
            if ki == 0:
                acc[i, 0] = ax + gx
                acc[i, 1] = ay + gy
            drho[i] = rhoi * dr

    return forces


@functools.cache
def renormalisation_loop(kernel):
    """``renormalisation(pos, rho, m, kind, start, index, h, px, py, eta2, kinv, lnorm)``:
    per particle, the inverse of L_a = sum_b V_b (r_b - r_a) (x) grad_a W_ab (Bonet & Lok
    1999; neighbours of every kind) as rows (i00, i01, i10, i11) of ``kinv`` (n, 4), the
    identity for wall particles and where L is near singular
    (:func:`sphkit.sph.terms.inverse_renormalisation`), and the Laplacian moment n_a
    (:func:`sphkit.sph.terms.laplacian_moment`, 1 for walls and where it is below 0.5) in
    ``lnorm``."""
    ops = kernel_ops(kernel)
    dwdr = ops.dwdr
    support = ops.support
    geometry = terms.pair_geometry
    inverse = terms.inverse_renormalisation
    moment = terms.laplacian_moment

    @jit(parallel=True)
    def renormalisation(pos, rho, m, kind, start, index, h, px, py, eta2, kinv, lnorm):
        rc2 = (support * h) ** 2
        for i in prange(pos.shape[0]):
            l00 = 0.0
            l01 = 0.0
            l10 = 0.0
            l11 = 0.0
            nrm = 0.0
            if kind[i] == 0:
                for k in range(start[i], start[i + 1]):
                    j = index[k]
                    dx, dy, r2 = geometry(pos, i, j, px, py)
                    if r2 >= rc2 or r2 == 0.0:
                        continue
                    r = math.sqrt(r2)
                    vol = m[j] / rho[j]
                    dw = dwdr(r, h)
                    nrm += moment(vol, dw * r, r2, eta2)
                    f = vol * dw / r
                    l00 -= dx * f * dx
                    l01 -= dx * f * dy
                    l10 -= dy * f * dx
                    l11 -= dy * f * dy
            i00, i01, i10, i11 = inverse(l00, l01, l10, l11)
            kinv[i, 0] = i00
            kinv[i, 1] = i01
            kinv[i, 2] = i10
            kinv[i, 3] = i11
            lnorm[i] = nrm if nrm > 0.5 else 1.0

    return renormalisation


@functools.cache
def transport_loop(kernel):
    """The transport-velocity formulation of Adami, Hu & Adams (2013), one pass for fluid
    rows a, added to the force loop's results: the particles move with u~ = u + w, w = u~ - u
    (``dvel``, m/s), so

    drho_a/dt += rho_a sum_b V_b w_ab . grad_a W_ab   (continuity along u~)
    du_a/dt   += sum_b (V_a^2 + V_b^2) / m_a (A_a + A_b)/2 . grad_a W_ab,  A = rho u (x) w
    dw_a/dt    = -sum_b pb (V_a^2 + V_b^2) / m_a grad_a W_ab   (written to ``acc_bg``)

    (:func:`sphkit.sph.terms.transport_stress`, :func:`sphkit.sph.terms.transport_background`);
    neighbours of every kind count, walls with w = 0 and their own velocity."""
    pair = kernel_ops(kernel).pair
    continuity = terms.continuity
    background = terms.transport_background
    stress = terms.transport_stress

    @jit(parallel=True)
    def transport(pos, vel, dvel, rho, m, kind, start, index, h, px, py, pb, acc, drho,
                  acc_bg):
        for i in prange(pos.shape[0]):
            acc_bg[i, 0] = 0.0
            acc_bg[i, 1] = 0.0
            if kind[i] != 0:
                continue
            vol_i = m[i] / rho[i]
            ax = 0.0
            ay = 0.0
            bx = 0.0
            by = 0.0
            dr = 0.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx, dy, r2, fr = pair(pos, i, j, px, py, h)
                if fr == 0.0:
                    continue
                gwx = fr * dx
                gwy = fr * dy
                vol_j = m[j] / rho[j]
                if kind[j] == 0:
                    wjx = dvel[j, 0]
                    wjy = dvel[j, 1]
                else:
                    wjx = 0.0
                    wjy = 0.0
                dr += continuity(vol_j, dvel[i, 0] - wjx, dvel[i, 1] - wjy, gwx, gwy)
                sx, sy = stress(m[i], vol_i, vol_j, rho[i], rho[j], vel[i, 0], vel[i, 1],
                                dvel[i, 0], dvel[i, 1], vel[j, 0], vel[j, 1], wjx, wjy, gwx,
                                gwy)
                ax += sx
                ay += sy
                c = background(m[i], vol_i, vol_j, pb)
                bx -= c * gwx
                by -= c * gwy
            acc[i, 0] += ax
            acc[i, 1] += ay
            drho[i] += rho[i] * dr
            acc_bg[i, 0] = bx
            acc_bg[i, 1] = by

    return transport


@functools.cache
def _eos_loops():
    """The Tait loops (a factory so that they capture the terms, see the module docstring)."""
    pressure = terms.tait_pressure
    density = terms.tait_density

    @jit(parallel=True)
    def tait_pressure_loop(rho, p, material, kind, rho0, B, gamma, pb, wall_continuity):
        """p = B ((rho / rho0)^gamma - 1) + pb (:func:`sphkit.sph.terms.tait_pressure`) for
        fluid (and walls integrated by continuity), per material: ``rho0``, ``B`` arrays."""
        for i in prange(rho.shape[0]):
            if kind[i] == 0 or (wall_continuity and kind[i] == 1):
                k = material[i]
                p[i] = pressure(rho[i], rho0[k], B[k], gamma, pb)

    @jit(parallel=True)
    def tait_density_loop(rows, rho, p, material, rho0, B, gamma, pb):
        """Inverse of the Tait equation (:func:`sphkit.sph.terms.tait_density`) for the given
        rows (walls with extrapolated pressure)."""
        for t in prange(rows.shape[0]):
            i = rows[t]
            k = material[i]
            rho[i] = density(p[i], rho0[k], B[k], gamma, pb)

    return tait_pressure_loop, tait_density_loop


tait_pressure_loop, tait_density_loop = _eos_loops()


@functools.cache
def shift_gradient_loop(kernel):
    """Concentration gradient for particle shifting (Lind et al. 2012, eq. 16):
    grad C_a = sum_b V_b (1 + R (W_ab / W(dx))^n) grad_a W_ab, R = 0.2, n = 4
    (:func:`sphkit.sph.terms.shifting_weight`), for fluid rows; neighbours of every kind
    count."""
    ops = kernel_ops(kernel)
    w = ops.w
    dwdr = ops.dwdr
    support = ops.support
    geometry = terms.pair_geometry
    weight = terms.shifting_weight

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
                ddx, ddy, r2 = geometry(pos, i, j, px, py)
                r = math.sqrt(r2)
                if r >= rc or r == 0.0:
                    continue
                f = m[j] / rho[j] * weight(w(r, h), wdx) * dwdr(r, h) / r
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

"""Jitted loops of the three-step incompressible scheme (arrays and scalars only).

Every pair loop is in gather form (iteration i writes only row i) over the Verlet CSR pair
list of :class:`sphkit.sph.neighbors.NeighborList`, so ``prange`` is race-free, and each is built
per kernel by a memoised factory (the kernel's ``w`` / ``dwdr`` are inlined by numba).
Conventions as in :mod:`sphkit.sph.kernel_ops`: r_ab = r_a - r_b, grad_a W_ab = dW/dr r_ab / r,
and ``fr = dW/dr / r`` (<= 0), so r_ab . grad_a W_ab = fr r^2.

Where every term of a sum carries W or dW/dr, the loops do not test r < support: the
kernels are zero beyond their support and written without branches, so a pair in the
Verlet skin adds exactly 0, and the mispredicted test cost more than the arithmetic it
skipped. Loops that count neighbours or add matrix entries keep the test.

Equation numbers refer to REFERENCE.md.
"""

import functools
import math

import numpy as np

from sphkit.sph import terms
from sphkit.sph.jit import jit, prange
from sphkit.sph.kernel_ops import kernel_ops

#: row types of the pressure Poisson system
NO_ROW, LAPLACE_ROW, EXTRAPOLATION_ROW = 0, 1, 2


def momentum_terms(multiphase: bool) -> terms.MomentumTerms:
    """The pressure and viscous terms of isph_three_step's momentum equation: the mass forms
    (REFERENCE.md (40) and (21)), or with ``multiphase`` (several densities: materials, or
    rigid bodies whose particles carry the body's density) the volume forms. The viscous
    step, the projection and the body stage (``ISPHThreeStep.body_terms``) all take them
    from here, so the body reaction is that of the terms the fluid feels."""
    return terms.VOLUME_FORMS if multiphase else terms.MASS_FORMS


@functools.cache
def viscous_loop(kernel, physical=True, artificial=False, multiphase=False):
    """Shao-Lo viscous acceleration, eq. (21), for the particles in ``rows``:

    a_a = sum_b 4 m_b (mu_a + mu_b) (r_ab . grad_a W_ab) / ((rho_a + rho_b)^2 (r_ab^2 + eta^2))
          (u_a - u_b)

    With ``multiphase`` (several densities) in the volume form
    a_a = (1 / rho_a) sum_b V_b (mu_a + mu_b) (r_ab . grad_a W_ab) / (r_ab^2 + eta^2) u_ab,
    V_b = m_b / rho_b: the same for a uniform density, but across a density jump (21) scales
    the shear stress by 4 rho_a rho_b / (rho_a + rho_b)^2 (0.90 at a ratio of 1.95, 0.80 at
    2.65) and unequally on the two sides; the volume form keeps the stress mu du/dn and
    m_a a_a = -m_b a_b pairwise.

    Wall neighbours (kind != 0) take mu_b = mu_a and the velocity ``vwall`` (the boundary
    plugin's no-slip/free-slip velocity). With ``artificial``, Monaghan's (1992) artificial
    viscosity is added: -sum_b m_b Pi_ab grad_a W_ab, Pi_ab = -alpha c h (u_ab . r_ab) /
    ((r_ab^2 + eta^2) (rho_a + rho_b) / 2) for approaching pairs, all neighbours with their own
    velocity (static walls: 0), as in the wcsph scheme. Writes ``acc[a]`` for a in rows.
    The terms are :func:`momentum_terms` ``(multiphase).viscous`` and
    :func:`sphkit.sph.terms.artificial_viscosity`.
    """
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    viscous_term = momentum_terms(multiphase).viscous
    artificial_term = terms.artificial_viscosity
    dwdr = ops.dwdr

    @jit(parallel=True)
    def viscous(rows, pos, vel, vwall, rho, m, mu, kind, start, index, h, px, py, eta2, alpha,
                c, acc):
        for t in prange(rows.shape[0]):
            i = rows[t]
            ax = 0.0
            ay = 0.0
            rhoi = rho[i]
            mui = mu[i] if physical else 0.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx, dy, r2 = geometry(pos, i, j, px, py)
                if r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                fr = dwdr(r, h) / r
                # selects and min() instead of branches: the kind of a neighbour and the
                # sign of u_ab . r_ab vary from pair to pair, and mispredicted branches made
                # this loop about 1.5 times slower (measured on the 12k dam break)
                if physical:
                    fluid = kind[j] == 0
                    vjx = vel[j, 0] if fluid else vwall[j, 0]
                    vjy = vel[j, 1] if fluid else vwall[j, 1]
                    muj = mu[j] if fluid else mui
                    f = viscous_term(m[j], rhoi, rho[j], mui, muj, fr * r2, r2, eta2)
                    ax += f * (vel[i, 0] - vjx)
                    ay += f * (vel[i, 1] - vjy)
                if artificial:
                    # m_b Pi_ab, 0 for receding pairs (the term takes min(vr, 0), no branch)
                    vr = (vel[i, 0] - vel[j, 0]) * dx + (vel[i, 1] - vel[j, 1]) * dy
                    g = artificial_term(m[j], rhoi, rho[j], vr, r2, h, alpha, c, eta2) * fr
                    ax -= g * dx
                    ay -= g * dy
            acc[i, 0] = ax
            acc[i, 1] = ay

    return viscous


@functools.cache
def number_density_loop(kernel):
    """Per particle (every kind): the number density sigma_a = sum_b W_ab (self included,
    1/m^2) and the divergence of position div r_a = -sum_b (m_b / rho_b) r_ab . grad_a W_ab
    (2 inside a 2D fluid of full kernel support, about 1.2 on a free surface), and the
    number of fluid neighbours within the support ``nfluid``.

    Summation density is rho_a = m_a sigma_a (the number-density form of Hu & Adams 2006,
    identical to sum_b m_b W_ab for equal masses and sound across density jumps).
    """
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    w = ops.w
    dwdr = ops.dwdr
    support = ops.support

    @jit(parallel=True)
    def number_density(pos, rho, m, kind, start, index, h, px, py, sigma, divr, nfluid):
        rc2 = (support * h) ** 2
        w0 = w(0.0, h)
        for i in prange(pos.shape[0]):
            s = w0
            d = 0.0
            c = 0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx, dy, r2 = geometry(pos, i, j, px, py)
                r = math.sqrt(r2)
                s += w(r, h)
                c += (kind[j] == 0) & (r2 < rc2)
                d -= m[j] / rho[j] * dwdr(r, h) * r
            sigma[i] = s
            divr[i] = d
            nfluid[i] = c

    return number_density


@functools.cache
def continuity_loop(kernel):
    """Rate of density change, eqs. (31)-(32), in the form
    drho_a/dt = rho_a sum_b (m_b / rho_b) (u_a - u_b) . grad_a W_ab for a in ``rows``
    (neighbours of every kind with their own velocity: static walls have u = 0), the term
    :func:`sphkit.sph.terms.continuity`."""
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    continuity_term = terms.continuity
    dwdr = ops.dwdr

    @jit(parallel=True)
    def continuity(rows, pos, vel, rho, m, start, index, h, px, py, drho):
        for t in prange(rows.shape[0]):
            i = rows[t]
            acc = 0.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx, dy, r2 = geometry(pos, i, j, px, py)
                if r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                fr = dwdr(r, h) / r
                acc += continuity_term(m[j] / rho[j], vel[i, 0] - vel[j, 0],
                                       vel[i, 1] - vel[j, 1], fr * dx, fr * dy)
            drho[i] = rho[i] * acc

    return continuity


@functools.cache
def continuity_step_loop(kernel):
    """The end-of-step density rho_{t+1} = rho_t + dt drho/dt(u_bar) for a in ``rows``,
    with the continuity sum of :func:`continuity_loop` on the densities ``rho_t`` and the
    velocity that moved each particle over the step: u_bar = (u_t + u_{t+1}) / 2 for fluid
    (kind 0), u_{t+1} for bodies (kind 2, one velocity over the step), 0 for static walls.
    A free-surface particle (``surface``) takes m_a ``rho_scale`` instead (its reference
    density: p = 0 is imposed there, so its continuity density carries no information).
    Writes ``rho[a]``."""
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    continuity_term = terms.continuity
    dwdr = ops.dwdr

    @jit(parallel=True)
    def continuity_step(rows, pos, vel, vel_t, kind, rho_t, m, surface, rho_scale, dt,
                        start, index, h, px, py, rho):
        for t in prange(rows.shape[0]):
            i = rows[t]
            if surface[i]:
                rho[i] = m[i] * rho_scale
                continue
            uix = 0.5 * (vel[i, 0] + vel_t[i, 0])
            uiy = 0.5 * (vel[i, 1] + vel_t[i, 1])
            acc = 0.0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx, dy, r2 = geometry(pos, i, j, px, py)
                if r2 == 0.0:
                    continue
                # u_bar_j = a u_{t+1} + b u_t by kind, without branches (see viscous_loop)
                kj = kind[j]
                a = 0.5 if kj == 0 else (1.0 if kj == 2 else 0.0)
                b = 0.5 if kj == 0 else 0.0
                ujx = a * vel[j, 0] + b * vel_t[j, 0]
                ujy = a * vel[j, 1] + b * vel_t[j, 1]
                r = math.sqrt(r2)
                fr = dwdr(r, h) / r
                acc += continuity_term(m[j] / rho_t[j], uix - ujx, uiy - ujy, fr * dx, fr * dy)
            rho[i] = rho_t[i] * (1.0 + dt * acc)

    return continuity_step


@functools.cache
def ppe_loops(kernel, multiphase=False):
    """``(fill, compact)``: the pressure Poisson matrix straight from the pair list.

    With ``multiphase`` (several densities) the Laplacian coefficient is
    c_ab = 4 V_b |r_ab . grad_a W_ab| / ((rho_a + rho_b) (r_ab^2 + eta^2)), V_b = m_b / rho_b,
    and a wall or body neighbour counts with rho_b = rho_a: equal to (38) for a uniform
    density, while across a density jump it is the flux form of div(grad p / rho) with the
    harmonic mean 2 / (rho_a + rho_b) of 1 / rho on the pair (V_a c_ab = V_b c_ba). (38)
    weights the pair by 8 rho_b / (rho_a + rho_b)^2 instead: 1.79 / rho_w for water next to
    sand of 1950 kg/m3 and 0.92 / rho_w the other way, so the flux that leaves one side does
    not enter the other.

    Unknowns are numbered 0..n-1; ``rowpart[r]`` is the particle that owns unknown r and
    ``col[b]`` the unknown whose value particle b takes (-1: b has the fixed pressure
    ``pfix[b]``, e.g. 0 on the free surface; a dummy wall particle may share its edge
    particle's unknown). ``rowtype[a]`` selects the equation of a's row:

    * LAPLACE_ROW, the Shao-Lo Laplacian (38) with the source (37):
      sum_b c_ab (p_a - p_b) = src_a,  c_ab = 8 m_b |r_ab . grad_a W_ab| /
      ((rho_a + rho_b)^2 (r_ab^2 + eta^2)) >= 0, i.e. -div(grad p / rho)_a = src_a with
      src_a = (rho*_a - rho_0) / (rho_0 dt^2).
    * EXTRAPOLATION_ROW (walls), Adami et al. (2012) as an implicit equation:
      p_w - sum_f W_wf p_f / sum_f W_wf = sum_f W_wf rho_f g . r_wf / sum_f W_wf over fluid
      neighbours f (r_wf = r_w - r_f; the hydrostatic term carries the body force into the
      wall, so the fluid's density source must not count it again).

    ``fill`` writes row r into the padded slice [pstart[r], pstart[r+1]) of ``pcols`` /
    ``pvals`` with the diagonal first and, when ``aliased`` (some unknown is shared by
    several particles), repeated columns merged (a linear search per entry, skipped when
    every unknown has one particle: benchmarks/bench_isph.py measured the 12k dam break's
    assembly at 7.8 ms per step before and 6.2 ms after, in runs that vary by ~8%), its
    length into ``rowlen``, its right-hand side into ``rhs`` and its diagonal into ``diag``;
    ``compact`` copies the rows into CSR arrays given ``indptr`` = cumsum(rowlen).
    The coefficients are :func:`sphkit.sph.terms.laplacian_mass` and ``laplacian_volume``.
    """
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    laplacian_mass = terms.laplacian_mass
    laplacian_volume = terms.laplacian_volume
    w = ops.w
    dwdr = ops.dwdr
    support = ops.support

    @jit(parallel=True)
    def fill(rowpart, rowtype, col, pfix, src, pos, rho, m, kind, start, index, h, px, py,
             eta2, gx, gy, pstart, pcols, pvals, rowlen, rhs, diag, aliased):
        rc2 = (support * h) ** 2
        for r in prange(rowpart.shape[0]):
            a = rowpart[r]
            base = pstart[r]
            pcols[base] = r
            n = 1
            d = 0.0
            b_r = 0.0
            if rowtype[a] == 1 and not aliased and not multiphase:
                # every pair is written to the next free slot and the slot is kept only if
                # the pair is an entry: no branch on the distance or on a fixed neighbour
                # (c is exactly 0 beyond the support, where dW/dr = 0)
                rhoa = rho[a]
                b_r = src[a]
                for k in range(start[a], start[a + 1]):
                    j = index[k]
                    dx, dy, r2 = geometry(pos, a, j, px, py)
                    rr = math.sqrt(r2)
                    c = laplacian_mass(m[j], rhoa, rho[j], dwdr(rr, h) * rr, r2, eta2)
                    cj = col[j]
                    d += c
                    fixed = cj < 0
                    b_r += c * pfix[j] if fixed else 0.0
                    pcols[base + n] = cj
                    pvals[base + n] = -c
                    n += (r2 < rc2) & (not fixed)
            elif rowtype[a] == 1:
                rhoa = rho[a]
                b_r = src[a]
                for k in range(start[a], start[a + 1]):
                    j = index[k]
                    dx, dy, r2 = geometry(pos, a, j, px, py)
                    if r2 >= rc2 or r2 == 0.0:
                        continue
                    rr = math.sqrt(r2)
                    if multiphase:
                        rhob = rho[j] if kind[j] == 0 else rhoa
                        c = laplacian_volume(m[j] / rho[j], rhoa, rhob, dwdr(rr, h) * rr, r2,
                                             eta2)
                    else:
                        c = laplacian_mass(m[j], rhoa, rho[j], dwdr(rr, h) * rr, r2, eta2)
                    cj = col[j]
                    if cj == r:
                        continue  # an alias of this unknown: p_a - p_a = 0
                    d += c
                    if cj < 0:
                        b_r += c * pfix[j]
                        continue
                    found = False
                    if aliased:  # several particles may share an unknown: merge repeats
                        for q in range(base + 1, base + n):
                            if pcols[q] == cj:
                                pvals[q] -= c
                                found = True
                                break
                    if not found:
                        pcols[base + n] = cj
                        pvals[base + n] = -c
                        n += 1
            elif rowtype[a] == 2:
                sw = 0.0
                for k in range(start[a], start[a + 1]):
                    j = index[k]
                    if kind[j] != 0:
                        continue
                    dx, dy, r2 = geometry(pos, a, j, px, py)
                    if r2 >= rc2:
                        continue
                    sw += w(math.sqrt(r2), h)
                d = 1.0
                if sw > 0.0:
                    for k in range(start[a], start[a + 1]):
                        j = index[k]
                        if kind[j] != 0:
                            continue
                        dx, dy, r2 = geometry(pos, a, j, px, py)
                        if r2 >= rc2:
                            continue
                        c = w(math.sqrt(r2), h) / sw
                        b_r += c * rho[j] * (gx * dx + gy * dy)
                        cj = col[j]
                        if cj < 0:
                            b_r += c * pfix[j]
                            continue
                        found = False
                        if aliased:
                            for q in range(base + 1, base + n):
                                if pcols[q] == cj:
                                    pvals[q] -= c
                                    found = True
                                    break
                        if not found:
                            pcols[base + n] = cj
                            pvals[base + n] = -c
                            n += 1
            else:
                d = 1.0
            pvals[base] = d
            rowlen[r] = n
            rhs[r] = b_r
            diag[r] = d

    @jit(parallel=True)
    def compact(pstart, pcols, pvals, indptr, indices, data):
        for r in prange(indptr.shape[0] - 1):
            s = pstart[r]
            o = indptr[r]
            for q in range(indptr[r + 1] - o):
                indices[o + q] = pcols[s + q]
                data[o + q] = pvals[s + q]

    return fill, compact


@functools.cache
def pressure_gradient_loop(kernel, multiphase=False):
    """(grad p / rho)_a for a in ``rows``, eq. (40) without -dt, in one of three forms:

    * symmetric (the paper's): sum_b m_b (p_a / rho_a^2 + p_b / rho_b^2) grad_a W_ab; for a
      free-surface particle when ``mirror`` is set (eqs. 49-51: a mirror of each neighbour b
      across a, with p = -p_b, doubles b's term while p_a = 0) the terms of p_a = 0, doubled.
      With ``multiphase`` (several densities) in the volume form
      (1 / rho_a) sum_b V_b (p_a + p_b) grad_a W_ab, V_b = m_b / rho_b (Colagrossi & Landrini
      2003): equal for a uniform density and as conservative, but exact for a linear
      pressure across a density jump, where (40) leaves a spurious
      p (rho_b / rho_a^2 - 1 / rho_b) V_b grad W per neighbour of the other phase (for water
      next to sand at 1950 kg/m3 and 10 kPa: ~ 10 m/s^2);
    * ``corrected``: L_a^-1 sum_b V_b (p_b - p_a) grad_a W_ab / rho_a with the renormalisation
      matrix L_a = -sum_b V_b r_ab (x) grad_a W_ab (first-order consistent where the support
      is cut; falls back to the uncorrected sum when L_a is near singular);
    * where ``fit[a]``: the slope of the weighted least-squares plane
      p ~ c + b . (r_b - r_a) through the neighbours b (and a) whose ``fixed`` flag is off,
      weights V_b W_ab; b / rho_a (needs 4 points and a well-conditioned fit, else the
      form above). For particles on and next to a free surface, where p = 0 is imposed on the
      surface particles while the Poisson solution places its zero about dx/2 beyond them.

    Neighbours of every kind count (walls with their pressure and density). The symmetric
    and volume forms are :func:`momentum_terms` ``(multiphase).pressure``.
    """
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    pressure = momentum_terms(multiphase).pressure
    w = ops.w
    dwdr = ops.dwdr
    support = ops.support

    @jit(parallel=True)
    def pressure_gradient(rows, surface, mirror, corrected, fit, fixed, pos, rho, p, m,
                          start, index, h, px, py, out):
        rc2 = (support * h) ** 2
        for t in prange(rows.shape[0]):
            i = rows[t]
            if fit[i]:
                # least-squares linear fit p ~ a + b . (r_j - r_i) over the neighbours whose
                # pressure was solved for (self included if so), weights V_j W_ij
                s00 = 0.0
                s01 = 0.0
                s02 = 0.0
                s11 = 0.0
                s12 = 0.0
                s22 = 0.0
                q0 = 0.0
                q1 = 0.0
                q2 = 0.0
                nfit = 0
                for k in range(start[i], start[i + 1] + 1):
                    j = i if k == start[i + 1] else index[k]
                    if fixed[j]:
                        continue
                    dx, dy, r2 = geometry(pos, i, j, px, py)
                    dx = -dx
                    dy = -dy
                    if r2 >= rc2:
                        continue
                    wj = m[j] / rho[j] * w(math.sqrt(r2), h)
                    s00 += wj
                    s01 += wj * dx
                    s02 += wj * dy
                    s11 += wj * dx * dx
                    s12 += wj * dx * dy
                    s22 += wj * dy * dy
                    q0 += wj * p[j]
                    q1 += wj * p[j] * dx
                    q2 += wj * p[j] * dy
                    nfit += 1
                c00 = s11 * s22 - s12 * s12
                c01 = s02 * s12 - s01 * s22
                c02 = s01 * s12 - s02 * s11
                det = s00 * c00 + s01 * c01 + s02 * c02
                scale = s00 * (s11 + s22)
                if nfit >= 4 and det > 1e-3 * scale * (s11 + s22):
                    c11 = s00 * s22 - s02 * s02
                    c12 = s01 * s02 - s00 * s12
                    c22 = s00 * s11 - s01 * s01
                    bx = (c01 * q0 + c11 * q1 + c12 * q2) / det
                    by = (c02 * q0 + c12 * q1 + c22 * q2) / det
                    out[i, 0] = bx / rho[i]
                    out[i, 1] = by / rho[i]
                    continue
            double = mirror and surface[i] and not corrected
            pi = 0.0 if double else p[i]
            gx = 0.0
            gy = 0.0
            if corrected:
                # renormalised: L^-1 sum_b V_b (p_b - p_a) grad W, L = -sum_b V_b r (x) grad W
                l00 = 0.0
                l01 = 0.0
                l11 = 0.0
                for k in range(start[i], start[i + 1]):
                    j = index[k]
                    dx, dy, r2 = geometry(pos, i, j, px, py)
                    if r2 == 0.0:
                        continue
                    r = math.sqrt(r2)
                    f = m[j] / rho[j] * dwdr(r, h) / r
                    l00 -= f * dx * dx
                    l01 -= f * dx * dy
                    l11 -= f * dy * dy
                    gx += f * (p[j] - pi) * dx
                    gy += f * (p[j] - pi) * dy
                det = l00 * l11 - l01 * l01
                if det > 0.0625 * (l00 + l11) * (l00 + l11):
                    cx = (l11 * gx - l01 * gy) / det
                    cy = (l00 * gy - l01 * gx) / det
                    gx = cx
                    gy = cy
                out[i, 0] = gx / rho[i]
                out[i, 1] = gy / rho[i]
                continue
            for k in range(start[i], start[i + 1]):
                j = index[k]
                dx, dy, r2 = geometry(pos, i, j, px, py)
                if r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                f = pressure(m[j], rho[i], rho[j], pi, p[j]) * dwdr(r, h) / r
                gx += f * dx
                gy += f * dy
            if double:
                gx *= 2.0
                gy *= 2.0
            out[i, 0] = gx
            out[i, 1] = gy

    return pressure_gradient


@jit(parallel=True)
def _jacobi_sweep(indptr, indices, data, diag, rhs, x, xnew):
    """One Jacobi sweep x_new = D^-1 (b - (A - D) x); returns ||D (x_new - x)||^2, which is
    the squared residual ||b - A x||^2 of the incoming x."""
    n = indptr.shape[0] - 1
    res = np.empty(n)
    for r in prange(n):
        acc = rhs[r]
        for q in range(indptr[r] + 1, indptr[r + 1]):  # the diagonal is stored first
            acc -= data[q] * x[indices[q]]
        xn = acc / diag[r]
        xnew[r] = xn
        e = diag[r] * (xn - x[r])
        res[r] = e * e
    return res.sum()


@jit
def jacobi_solve(indptr, indices, data, diag, rhs, x, tol, maxiter):
    """The paper's explicit iteration (39), P_a = (src_a + sum_b c_ab P_b) / sum_b c_ab, i.e.
    Jacobi on the assembled system. Iterates in place on ``x`` until ||b - A x|| <= tol ||b||
    or ``maxiter`` sweeps; returns (sweeps, relative residual of the returned x)."""
    bnorm = math.sqrt((rhs * rhs).sum())
    if bnorm == 0.0:
        bnorm = 1.0
    xnew = np.empty_like(x)
    it = 0
    rel = math.inf
    while it < maxiter:
        rel = math.sqrt(_jacobi_sweep(indptr, indices, data, diag, rhs, x, xnew)) / bnorm
        if rel <= tol:
            break  # x (before this sweep) already meets the tolerance
        x[:] = xnew
        it += 1
    if it == maxiter:
        rel = math.sqrt(_jacobi_sweep(indptr, indices, data, diag, rhs, x, xnew)) / bnorm
    return it, rel


@jit(parallel=True)
def max_norm(v, rows):
    """Largest |v_i| over the given rows of an (n, 2) array."""
    out = np.zeros(rows.shape[0])
    for t in prange(rows.shape[0]):
        i = rows[t]
        out[t] = math.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
    return out.max() if rows.shape[0] else 0.0


@jit
def predict(rows, vel, acc, with_acc, dt, gx, gy, u_prime):
    """Steps 1-2 on the particles in ``rows``: u** = u_t + dt (a_visc + g) (a_visc = acc
    when ``with_acc``), and u' = u** - g dt."""
    for t in range(rows.shape[0]):
        i = rows[t]
        ux = vel[i, 0]
        uy = vel[i, 1]
        if with_acc:
            ux += dt * acc[i, 0]
            uy += dt * acc[i, 1]
        u_prime[i, 0] = ux
        u_prime[i, 1] = uy
        vel[i, 0] = ux + dt * gx
        vel[i, 1] = uy + dt * gy


@jit
def drift(rows, pos, vel, dt):
    """x* = x_t + dt u** for the particles in ``rows``."""
    for t in range(rows.shape[0]):
        i = rows[t]
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]


@jit
def correct(rows, vel, grad_p, pos, pos_t, vel_t, dt):
    """Step 3's projection for the particles in ``rows``: u_{t+1} = u** - dt grad_p,
    x_{t+1} = x_t + dt (u_{t+1} + u_t) / 2; returns the largest |u_{t+1} - u_t| (m/s)."""
    most = 0.0
    for t in range(rows.shape[0]):
        i = rows[t]
        ux = vel[i, 0] - dt * grad_p[i, 0]
        uy = vel[i, 1] - dt * grad_p[i, 1]
        vel[i, 0] = ux
        vel[i, 1] = uy
        pos[i, 0] = pos_t[i, 0] + 0.5 * dt * (ux + vel_t[i, 0])
        pos[i, 1] = pos_t[i, 1] + 0.5 * dt * (uy + vel_t[i, 1])
        dx = ux - vel_t[i, 0]
        dy = uy - vel_t[i, 1]
        most = max(most, dx * dx + dy * dy)
    return math.sqrt(most)


@functools.cache
def wall_impact_loop(kernel):
    """Explicit pressure of wall particles outside the implicit system (walls whose kernel
    support is not full: near splashes and above the water line), for w in ``rows``:

    p_w = max(0, sum_f W_wf [p_f + rho_f g . r_wf + rho_f max(0, u'_f . n_w) (n_w . r_wf) / dt]
          / sum_f W_wf),

    Adami's extrapolation plus the Neumann condition dp/dn = rho u' . n / dt of the
    projection for fluid approaching the wall, u' = u** - g dt (the body force's share is the
    hydrostatic term); n_w is the wall's unit normal into the wall. Fluid neighbours only.
    """
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    w = ops.w
    support = ops.support

    @jit(parallel=True)
    def wall_impact(rows, pos, vel, rho, p, kind, normal, start, index, h, px, py, gx, gy,
                    dt, out):
        rc2 = (support * h) ** 2
        for t in prange(rows.shape[0]):
            a = rows[t]
            nx = normal[a, 0]
            ny = normal[a, 1]
            sw = 0.0
            acc = 0.0
            for k in range(start[a], start[a + 1]):
                j = index[k]
                if kind[j] != 0:
                    continue
                dx, dy, r2 = geometry(pos, a, j, px, py)
                if r2 >= rc2:
                    continue
                wj = w(math.sqrt(r2), h)
                un = (vel[j, 0] - gx * dt) * nx + (vel[j, 1] - gy * dt) * ny
                if un < 0.0:
                    un = 0.0
                acc += wj * (p[j] + rho[j] * (gx * dx + gy * dy
                                              + un * (nx * dx + ny * dy) / dt))
                sw += wj
            out[a] = max(0.0, acc / sw) if sw > 0.0 else 0.0

    return wall_impact


@functools.cache
def shepard_density_loop(kernel):
    """Shepard re-initialisation of the density of the fluid particles in ``rows``
    (Colagrossi & Landrini 2003): rho_a = sum_f m_f W_af / sum_f (m_f / rho_f) W_af over fluid
    neighbours f of a's own material (self included). A uniform density is kept exactly,
    including next to free surfaces and interfaces; particle-scale noise is averaged out.
    (Over every material, a water particle next to sand of 1950 kg/m3 would take up to 24%
    more than its density and the sand up to 18% less: a compression that the next pressure
    solve removes by pushing the two materials apart.) Writes ``out[a]``."""
    ops = kernel_ops(kernel)
    geometry = terms.pair_geometry
    w = ops.w

    @jit(parallel=True)
    def shepard_density(rows, pos, rho, m, kind, material, start, index, h, px, py, out):
        w0 = w(0.0, h)
        for t in prange(rows.shape[0]):
            i = rows[t]
            num = m[i] * w0
            den = m[i] / rho[i] * w0
            for k in range(start[i], start[i + 1]):
                j = index[k]
                # weight 0 for walls and other materials, without a branch (see viscous_loop)
                same = (kind[j] == 0) & (material[j] == material[i])
                dx, dy, r2 = geometry(pos, i, j, px, py)
                wj = w(math.sqrt(r2), h) if same else 0.0
                num += m[j] * wj
                den += m[j] / rho[j] * wj
            out[i] = num / den

    return shepard_density


@functools.cache
def touches_loop(kernel):
    """``out[a]`` = True for a in ``rows`` if a or a neighbour within the kernel support has
    ``flag`` set (e.g. particles next to the free surface)."""
    support = kernel_ops(kernel).support
    geometry = terms.pair_geometry

    @jit(parallel=True)
    def touches(rows, flag, pos, start, index, h, px, py, out):
        rc2 = (support * h) ** 2
        for t in prange(rows.shape[0]):
            i = rows[t]
            hit = flag[i]
            if not hit:
                for k in range(start[i], start[i + 1]):
                    j = index[k]
                    if not flag[j]:
                        continue
                    dx, dy, r2 = geometry(pos, i, j, px, py)
                    if r2 < rc2:
                        hit = True
                        break
            out[i] = hit

    return touches

"""Naive NumPy references of the isph_three_step loops (plugins/schemes/_isph_loops.py):
every pair from a k-d tree, vectorised over pairs or written as plain Python over particles.
Slow and simple, used only to check the compiled loops."""

import numpy as np
from naive import kernel_values, pairs


def _geometry(kernel, pos, h):
    i, j = pairs(pos, kernel.support * h)
    d = pos[i] - pos[j]
    r2 = np.sum(d * d, axis=1)
    r = np.sqrt(r2)
    w, dw = kernel_values(kernel, r, h)
    return i, j, d, r2, r, w, dw


def _sum(i, values, n):
    values = np.asarray(values)
    if values.ndim == 1:
        return np.bincount(i, values, n)
    return np.column_stack([np.bincount(i, values[:, k], n) for k in range(values.shape[1])])


def viscous(kernel, pos, vel, vwall, rho, m, mu, kind, h, eta2, alpha, c, physical,
            artificial):
    """Shao-Lo viscous acceleration (21) plus Monaghan's artificial viscosity."""
    n = len(pos)
    i, j, d, r2, r, _, dw = _geometry(kernel, pos, h)
    fr = dw / r
    rs = rho[i] + rho[j]
    acc = np.zeros((n, 2))
    if physical:
        wall = kind[j] != 0
        vj = np.where(wall[:, None], vwall[j], vel[j])
        muj = np.where(wall, mu[i], mu[j])
        f = 4 * m[j] * (mu[i] + muj) * fr * r2 / (rs**2 * (r2 + eta2))
        acc += _sum(i, f[:, None] * (vel[i] - vj), n)
    if artificial:
        vr = np.sum((vel[i] - vel[j]) * d, axis=1)
        pi_ab = np.where(vr < 0, -alpha * c * h * vr / ((r2 + eta2) * 0.5 * rs), 0.0)
        acc -= _sum(i, (m[j] * pi_ab * fr)[:, None] * d, n)
    return acc


def number_density(kernel, pos, rho, m, kind, h):
    """sigma = sum W (self included), div r = -sum V r dW/dr, fluid neighbour count."""
    n = len(pos)
    i, j, _, _, r, w, dw = _geometry(kernel, pos, h)
    w0, _ = kernel_values(kernel, np.zeros(1), h)
    sigma = _sum(i, w, n) + w0[0]
    divr = -_sum(i, m[j] / rho[j] * dw * r, n)
    nfluid = np.bincount(i, (kind[j] == 0).astype(float), n).astype(int)
    return sigma, divr, nfluid


def continuity(kernel, pos, vel, rho, m, h):
    """drho_a/dt = rho_a sum_b V_b (u_a - u_b) . grad_a W_ab."""
    n = len(pos)
    i, j, d, _, r, _, dw = _geometry(kernel, pos, h)
    gw = (dw / r)[:, None] * d
    return rho * _sum(i, m[j] / rho[j] * np.sum((vel[i] - vel[j]) * gw, axis=1), n)


def ppe_system(kernel, rowpart, rowtype, col, pfix, src, pos, rho, m, kind, h, eta2, g):
    """The PPE as a dense matrix and right-hand side, row by row as documented in
    _isph_loops.ppe_loops."""
    nrow = len(rowpart)
    A = np.zeros((nrow, nrow))
    b = np.zeros(nrow)
    i, j, d, r2, r, w, dw = _geometry(kernel, pos, h)
    for row, a in enumerate(rowpart):
        sel = i == a
        js, ds, r2s, rs_, ws, dws = j[sel], d[sel], r2[sel], r[sel], w[sel], dw[sel]
        if rowtype[a] == 1:
            b[row] += src[a]
            for jj, r2j, rj, dwj in zip(js, r2s, rs_, dws, strict=True):
                c = -8 * m[jj] * dwj * rj / ((rho[a] + rho[jj]) ** 2 * (r2j + eta2))
                if col[jj] == row:
                    continue
                A[row, row] += c
                if col[jj] < 0:
                    b[row] += c * pfix[jj]
                else:
                    A[row, col[jj]] -= c
        elif rowtype[a] == 2:
            A[row, row] = 1.0
            fl = kind[js] == 0
            sw = ws[fl].sum()
            if sw > 0:
                for jj, dj, wj in zip(js[fl], ds[fl], ws[fl], strict=True):
                    c = wj / sw
                    b[row] += c * rho[jj] * (g @ dj)
                    if col[jj] < 0:
                        b[row] += c * pfix[jj]
                    else:
                        A[row, col[jj]] -= c
        else:
            A[row, row] = 1.0
    return A, b


def pressure_gradient(kernel, pos, rho, p, m, surface, mirror, corrected, fit, fixed, h):
    """(grad p / rho) in the forms documented in _isph_loops.pressure_gradient_loop."""
    n = len(pos)
    out = np.zeros((n, 2))
    i, j, d, _, r, w, dw = _geometry(kernel, pos, h)
    w0, _ = kernel_values(kernel, np.zeros(1), h)
    for a in range(n):
        sel = i == a
        js, ds, rs_, ws, dws = j[sel], d[sel], r[sel], w[sel], dw[sel]
        if fit[a]:
            pts = [(a, np.zeros(2), w0[0])] if not fixed[a] else []
            pts += [(jj, -dj, wj) for jj, dj, wj in zip(js, ds, ws, strict=True)
                    if not fixed[jj]]
            if len(pts) >= 4:
                X = np.array([[1.0, q[1][0], q[1][1]] for q in pts])
                wt = np.array([m[q[0]] / rho[q[0]] * q[2] for q in pts])
                y = np.array([p[q[0]] for q in pts])
                M = X.T @ (wt[:, None] * X)
                scale = M[0, 0] * (M[1, 1] + M[2, 2])
                if np.linalg.det(M) > 1e-3 * scale * (M[1, 1] + M[2, 2]):
                    coef = np.linalg.solve(M, X.T @ (wt * y))
                    out[a] = coef[1:] / rho[a]
                    continue
        gw = (dws / rs_)[:, None] * ds
        if corrected:
            vol = m[js] / rho[js]
            L = -np.einsum("k,ki,kj->ij", vol, ds, gw)
            gsum = np.sum((vol * (p[js] - p[a]))[:, None] * gw, axis=0)
            tr = np.trace(L)
            if np.linalg.det(L) > 0.0625 * tr * tr:
                gsum = np.linalg.solve(L, gsum)
            out[a] = gsum / rho[a]
            continue
        double = mirror and surface[a]
        pa = 0.0 if double else p[a]
        g = np.sum((m[js] * (pa / rho[a] ** 2 + p[js] / rho[js] ** 2))[:, None] * gw, axis=0)
        out[a] = 2 * g if double else g
    return out


def wall_impact(kernel, pos, vel, rho, p, kind, normal, h, g, dt, rows):
    """Explicit wall pressure of _isph_loops.wall_impact_loop, for the given rows."""
    out = np.zeros(len(pos))
    i, j, d, _, _, w, _ = _geometry(kernel, pos, h)
    for a in rows:
        sel = (i == a) & (kind[j] == 0)
        js, ds, ws = j[sel], d[sel], w[sel]
        if ws.sum() == 0:
            continue
        un = np.maximum(0.0, (vel[js] - g * dt) @ normal[a])
        terms = p[js] + rho[js] * (ds @ g + un * (ds @ normal[a]) / dt)
        out[a] = max(0.0, np.sum(ws * terms) / ws.sum())
    return out


def shepard_density(kernel, pos, rho, m, kind, h):
    """rho_a = sum_f m_f W / sum_f (m_f / rho_f) W over fluid neighbours and self."""
    n = len(pos)
    i, j, _, _, _, w, _ = _geometry(kernel, pos, h)
    w0, _ = kernel_values(kernel, np.zeros(1), h)
    fl = kind[j] == 0
    num = _sum(i[fl], m[j[fl]] * w[fl], n) + m * w0[0]
    den = _sum(i[fl], m[j[fl]] / rho[j[fl]] * w[fl], n) + m / rho * w0[0]
    return num / den


def touches(kernel, pos, flag, h):
    """True where the particle or a neighbour within the support is flagged."""
    i, j, _, _, _, _, _ = _geometry(kernel, pos, h)
    out = flag.copy()
    np.logical_or.at(out, i, flag[j])
    return out

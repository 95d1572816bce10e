"""Naive NumPy references of the hot loops: every pair from a k-d tree, vectorised over
pairs. Slow and simple, used only to check the compiled loops."""

import numpy as np
from scipy.spatial import cKDTree


def pairs(pos, rc):
    """Ordered pairs (i, j), i != j, with |r_ij| < rc."""
    p = np.array(sorted(cKDTree(pos).query_pairs(rc)), dtype=np.int64).reshape(-1, 2)
    i = np.concatenate([p[:, 0], p[:, 1]])
    j = np.concatenate([p[:, 1], p[:, 0]])
    return i, j


def kernel_values(kernel, r, h):
    f = np.vectorize(kernel.f)
    df = np.vectorize(kernel.df)
    return kernel.sigma2d / h**2 * f(r / h), kernel.sigma2d / h**3 * df(r / h)


def wcsph_forces(kernel, pos, vel, vwall, rho, p, m, mu, kind, h, alpha, c0, delta, g,
                 viscous, wall_continuity, material=None):
    """acc and drho exactly as documented in plugins/schemes/_wcsph_loops.force_loop."""
    n = len(pos)
    i, j = pairs(pos, kernel.support * h)
    d = pos[i] - pos[j]
    r2 = np.sum(d * d, axis=1)
    r = np.sqrt(r2)
    _, dw = kernel_values(kernel, r, h)
    gw = (dw / r)[:, None] * d
    u = vel[i] - vel[j]
    vol = m[j] / rho[j]
    drho_pair = rho[i] * vol * np.sum(u * gw, axis=1)
    material = np.zeros(n, dtype=int) if material is None else material
    both_fluid = (kind[i] == 0) & (kind[j] == 0) & (material[i] == material[j])
    if delta > 0:
        drho_pair += np.where(both_fluid,
                              delta * h * c0 * 2 * (rho[j] - rho[i]) * (-(dw / r)) * vol, 0.0)
    drho = np.bincount(i, drho_pair, n)
    active = (kind == 0) | (wall_continuity & (kind == 1))
    drho[~active] = 0.0
    eta2 = (0.1 * h) ** 2
    coef = p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2
    vr = np.sum(u * d, axis=1)
    if alpha > 0:
        mu_ab = h * vr / (r2 + eta2)
        coef = coef + np.where(vr < 0, -alpha * c0 * mu_ab / (0.5 * (rho[i] + rho[j])), 0.0)
    f = -(m[j] * coef)[:, None] * gw
    if viscous:
        vj = np.where((kind[j] == 0)[:, None], vel[j], vwall[j])
        muj = np.where(kind[j] == 0, mu[j], mu[i])
        fv = 4 * m[j] * (mu[i] + muj) * (dw / r) * r2 / ((rho[i] + rho[j]) ** 2 * (r2 + eta2))
        f = f + fv[:, None] * (vel[i] - vj)
    acc = np.column_stack([np.bincount(i, f[:, 0], n), np.bincount(i, f[:, 1], n)]) + g
    acc[kind != 0] = 0.0
    return acc, drho


def velocity_gradient(kernel, pos, vel, vwall, kind, rho, m, h, form="standard"):
    """sphkit.sph.kernel_ops.velocity_gradient_loop: standard, renormalised (times L^-1 over
    every neighbour) or renormalised_fluid (both sums over fluid neighbours)."""
    n = len(pos)
    i, j = pairs(pos, kernel.support * h)
    if form == "renormalised_fluid":
        keep = kind[j] == 0
        i, j = i[keep], j[keep]
    d = pos[i] - pos[j]
    r = np.sqrt(np.sum(d * d, axis=1))
    _, dw = kernel_values(kernel, r, h)
    gw = (m[j] / rho[j] * dw / r)[:, None] * d
    vj = np.where((kind[j] == 0)[:, None], vel[j], vwall[j])
    du = vj - vel[i]
    grad = np.column_stack([np.bincount(i, du[:, a] * gw[:, b], n)
                            for a in range(2) for b in range(2)])
    if form != "standard":
        # L = sum V (r_b - r_a) (x) grad W; grad u <- grad u L^-1 where det L is large enough
        L = np.stack([np.bincount(i, -d[:, a] * gw[:, b], n) for a in range(2)
                      for b in range(2)], axis=1).reshape(n, 2, 2)
        det = np.linalg.det(L)
        tr = L[:, 0, 0] + L[:, 1, 1]
        ok = det > tr * tr / 16
        G = grad.reshape(n, 2, 2)
        G[ok] = G[ok] @ np.linalg.inv(L[ok])
        grad = G.reshape(n, 4)
    d01 = 0.5 * (grad[:, 1] + grad[:, 2])
    shear = np.sqrt(2 * (grad[:, 0] ** 2 + grad[:, 3] ** 2 + 2 * d01**2))
    return grad, shear

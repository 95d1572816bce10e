"""Kernel sums at arbitrary points, shared by the built-in probes.

For points x_k and particles j within the kernel support, the Shepard-normalised average of a
field f is ``sum_j V_j W(x_k - x_j) f_j / sum_j V_j W(x_k - x_j)`` with V_j = m_j / rho_j
(m^2 per m of width in 2D), and the kernel sum is ``sum_j V_j W(x_k - x_j)`` (dimensionless:
about 1 inside the fluid, 1/2 at a flat free surface). Pairs come from scipy's k-d tree
(``sparse_distance_matrix``, no Python loop over particles), kernel values from a jitted
loop specialised per kernel; periodic axes are handled by ghost copies of the particles
within a support of each periodic end.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from sphkit.api.particles import FLUID
from sphkit.api.probes import ProbeContext, Snapshot
from sphkit.sph.jit import jit
from sphkit.sph.kernel_ops import kernel_ops


@functools.cache
def weight_loop(kernel: type) -> Callable[[np.ndarray, float, np.ndarray], None]:
    """A jitted ``weights(r, h, out)``: out[k] = W(r[k], h) (1/m^2) of ``kernel``."""
    w = kernel_ops(kernel).w

    @jit
    def weights(r, h, out):
        for k in range(r.shape[0]):
            out[k] = w(r[k], h)

    return weights


def pairs(points: np.ndarray, pos: np.ndarray, rc: float,
          periodic: tuple[tuple[float, float] | None, tuple[float, float] | None]
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(point index, particle row, distance in m) of every pair closer than ``rc`` (m),
    through the periodic axes' images. Only particles within ``rc`` of the points' bounding
    box enter the k-d tree, so a probe over a small region costs O(n) masks, not a tree of
    every particle."""
    rows = np.arange(len(pos))
    src = pos
    for axis, span in enumerate(periodic):
        if span is None or len(src) == 0:
            continue
        lo, hi = span
        length = hi - lo
        low = src[:, axis] < lo + rc
        high = src[:, axis] > hi - rc
        up, down = src[low].copy(), src[high].copy()
        up[:, axis] += length
        down[:, axis] -= length
        rows = np.concatenate([rows, rows[low], rows[high]])
        src = np.concatenate([src, up, down])
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    lo, hi = points.min(axis=0) - rc, points.max(axis=0) + rc
    near = np.flatnonzero((src[:, 0] >= lo[0]) & (src[:, 0] <= hi[0])
                          & (src[:, 1] >= lo[1]) & (src[:, 1] <= hi[1]))
    src, rows = src[near], rows[near]  # the tree is built over the points' box only
    if len(src) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0)
    from scipy.spatial import cKDTree  # scipy only where a probe sums: not at import

    found = cKDTree(points).sparse_distance_matrix(cKDTree(src), rc, output_type="ndarray")
    return (found["i"].astype(np.int64), rows[found["j"]].astype(np.int64),
            found["v"].astype(np.float64))


def selection(snap: Snapshot, include_walls: bool) -> np.ndarray:
    """Rows a probe averages over: fluid, and wall and body particles with ``include_walls``."""
    if include_walls:
        return np.arange(len(snap.kind))
    return np.flatnonzero(snap.kind == FLUID)


def kernel_sums(ctx: ProbeContext, snap: Snapshot, points: np.ndarray, rows: np.ndarray,
                values: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(kernel sum sum_j V_j W_kj, Shepard average of ``values``) at each point, over the
    particle ``rows``; the average is NaN where no particle is within the support (and
    when ``values`` is None)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    k, j, r = pairs(points, snap.pos[rows], ctx.kernel.support * ctx.h, ctx.periodic)
    w = np.empty(len(r))
    weight_loop(ctx.kernel)(r, ctx.h, w)
    j = rows[j]
    vw = snap.mass[j] / snap.rho[j] * w
    total = np.bincount(k, weights=vw, minlength=len(points))
    avg = np.full(len(points), np.nan)
    if values is not None:
        num = np.bincount(k, weights=vw * values[j], minlength=len(points))
        ok = total > 0
        avg[ok] = num[ok] / total[ok]
    return total, avg

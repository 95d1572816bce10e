"""Hydrostatic pressure of particles laid on a lattice, column by column."""

from __future__ import annotations

import numpy as np


def column_hydrostatic(pos: np.ndarray, rho: np.ndarray, dx: float, g: float) -> np.ndarray:
    """Pressure (Pa) of each particle from the weight of the fluid above it in its lattice
    column: p_a = g dx (rho_a / 2 + sum of rho_b over the particles b stacked right above a,
    one spacing apart), so a layered column (oil over water, air over water) starts at
    p = g int rho dy with the density jumps where the layers meet.

    ``pos`` (n, 2) positions in m on a lattice of spacing ``dx`` (m), ``rho`` (n,) each
    particle's density (kg/m^3), ``g`` the magnitude of the vertical gravity (m/s^2). A
    column is the particles whose x lie within dx/2 of each other; a gap of more than 1.5 dx
    (a wall or an empty cell between two fluid bodies) starts the sum again, so fluid on an
    obstacle does not carry the weight of fluid below it or above the gap."""
    n = len(pos)
    if n == 0:
        return np.zeros(0)
    col = np.round((pos[:, 0] - pos[:, 0].min()) / dx).astype(np.int64)  # whole numbers
    order = np.lexsort((-pos[:, 1], col))  # each column from its top down
    c, y, w = col[order], pos[order, 1], rho[order] * g * dx
    new = np.ones(n, dtype=bool)  # the top particle of a contiguous stack
    new[1:] = (c[1:] != c[:-1]) | (y[:-1] - y[1:] > 1.5 * dx)
    above = np.cumsum(w) - w  # weight of every particle before this one in the order
    start = np.maximum.accumulate(np.where(new, np.arange(n), 0))
    p_sorted = above - above[start] + 0.5 * w
    p = np.empty(n)
    p[order] = p_sorted
    return p

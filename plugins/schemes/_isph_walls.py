"""Edge and dummy wall particles of the reference paper (section 2.7), found from geometry.

The paper's walls are a row of *edge* particles facing the fluid, solved in the pressure
Poisson equation, and behind them rows of *dummy* particles that take the pressure of their
edge particle. sphkit's scenes lay wall particles on the fluid's lattice, so the split is a
flood fill on that lattice: cells not occupied by a wall and connected to a cell holding
fluid are "wet"; a wall particle 8-adjacent to a wet cell is an edge particle; each dummy is
assigned the nearest edge particle.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from sphkit.errors import ConfigError


def split_edges(wall_pos: np.ndarray, fluid_pos: np.ndarray, dx: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(is_edge, edge_of)``: per wall particle, whether it is an edge particle and the index
    (into ``wall_pos``) of the edge particle whose pressure it takes (itself for an edge)."""
    nw = len(wall_pos)
    if nw == 0:
        return np.zeros(0, bool), np.zeros(0, np.int64)
    allpos = np.concatenate([wall_pos, fluid_pos])
    lo = allpos.min(axis=0)
    cells = np.rint((allpos - lo) / dx).astype(np.int64)
    off = np.abs((allpos - lo) / dx - cells)
    if off.max() > 0.25:
        raise ConfigError(
            "scheme.wall_pressure = 'ppe' needs wall and fluid particles on one lattice of "
            f"spacing dx = {dx:g} m (edge rows are found on it); some particles sit "
            f"{off.max():.2f} dx off it. Use wall_pressure = 'extrapolated'.")
    shape = cells.max(axis=0) + 1
    wall = np.zeros(shape, dtype=bool)
    wc = cells[:nw]
    wall[wc[:, 0], wc[:, 1]] = True
    labels, _ = ndimage.label(~wall)
    fc = cells[nw:]
    wet_labels = np.unique(labels[fc[:, 0], fc[:, 1]])
    wet_labels = wet_labels[wet_labels > 0]
    wet = np.isin(labels, wet_labels)
    near_wet = ndimage.binary_dilation(wet, structure=np.ones((3, 3), dtype=bool))
    is_edge = near_wet[wc[:, 0], wc[:, 1]]
    edges = np.flatnonzero(is_edge)
    edge_of = np.arange(nw, dtype=np.int64)
    if len(edges) == 0:
        return is_edge, edge_of
    dummies = np.flatnonzero(~is_edge)
    if len(dummies):
        _, k = cKDTree(wall_pos[edges]).query(wall_pos[dummies])
        edge_of[dummies] = edges[k]
    return is_edge, edge_of

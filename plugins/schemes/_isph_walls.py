"""Wall geometry for isph_three_step: edge and dummy particles, and wall normals.

The reference paper's walls (section 2.7) are a row of *edge* particles facing the fluid,
solved in the pressure Poisson equation, and behind them rows of *dummy* particles that take
the pressure of their edge particle. sphkit's scenes lay wall particles on the fluid's
lattice, so both are found by a flood fill on that lattice: cells not occupied by a wall and
connected to a cell holding fluid are "wet"; a wall particle 8-adjacent to a wet cell is an
edge particle; each dummy takes the nearest edge particle. A wall particle's normal points
from its nearest wet cell to it (into the wall).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from sphkit.api.errors import ConfigError


@dataclass
class WallGeometry:
    """Per wall particle (in the order given): edge flag, index of its edge particle, unit
    normal into the wall (zero if no wet cell exists)."""

    is_edge: np.ndarray
    edge_of: np.ndarray
    normal: np.ndarray


def wall_geometry(wall_pos: np.ndarray, fluid_pos: np.ndarray, dx: float) -> WallGeometry:
    nw = len(wall_pos)
    if nw == 0:
        return WallGeometry(np.zeros(0, bool), np.zeros(0, np.int64), np.zeros((0, 2)))
    allpos = np.concatenate([wall_pos, fluid_pos])
    lo = allpos.min(axis=0)  # no margin: the outer faces of the walls touch no cell
    cells = np.rint((allpos - lo) / dx).astype(np.int64)
    off = np.abs((allpos - lo) / dx - cells)
    if off.max() > 0.25:
        raise ConfigError(
            "isph_three_step needs wall and fluid particles on one lattice of spacing "
            f"dx = {dx:g} m to find wall rows and normals; some particles sit "
            f"{off.max():.2f} dx off it")
    shape = cells.max(axis=0) + 1
    wall = np.zeros(shape, dtype=bool)
    wc = cells[:nw]
    wall[wc[:, 0], wc[:, 1]] = True
    labels, _ = ndimage.label(~wall)
    fc = cells[nw:]
    wet_labels = np.unique(labels[fc[:, 0], fc[:, 1]])
    wet = np.isin(labels, wet_labels[wet_labels > 0])
    near_wet = ndimage.binary_dilation(wet, structure=np.ones((3, 3), dtype=bool))
    is_edge = near_wet[wc[:, 0], wc[:, 1]]
    edges = np.flatnonzero(is_edge)
    edge_of = np.arange(nw, dtype=np.int64)
    dummies = np.flatnonzero(~is_edge)
    if len(edges) and len(dummies):
        _, k = cKDTree(wall_pos[edges]).query(wall_pos[dummies])
        edge_of[dummies] = edges[k]
    normal = np.zeros((nw, 2))
    if wet.any():
        _, (ix, iy) = ndimage.distance_transform_edt(~wet, return_indices=True)
        d = np.column_stack([wc[:, 0] - ix[wc[:, 0], wc[:, 1]],
                             wc[:, 1] - iy[wc[:, 0], wc[:, 1]]]).astype(float)
        norm = np.linalg.norm(d, axis=1)
        ok = norm > 0
        normal[ok] = d[ok] / norm[ok, None]
    return WallGeometry(is_edge, edge_of, normal)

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


def fills_domain(wall_pos: np.ndarray, fluid_pos: np.ndarray, dx: float,
                 periodic: tuple[tuple[float, float] | None, tuple[float, float] | None]
                 ) -> bool:
    """Whether the fluid fills the space it can reach, so that it can have no free surface.

    The particles (m) are put on the lattice of spacing ``dx`` (m), wrapped into the period
    along each periodic axis (``periodic``: per axis the interval (lo, hi) in m, or None).
    The cells not holding a wall particle and connected (4-adjacency, across the periodic
    seams) to a cell holding fluid are the fluid's room; the domain is full when that room is
    enclosed (it reaches no face of the lattice's box along a non-periodic axis: walls all
    round) and every cell of it holds exactly one fluid particle. Particles that do not sit
    on one lattice (more than dx/4 off it, or two fluid particles in one cell) give False:
    the question is then left to the free-surface detector.
    """
    if len(fluid_pos) == 0:
        return False
    allpos = np.concatenate([wall_pos, fluid_pos]) if len(wall_pos) else fluid_pos.copy()
    allpos = np.asarray(allpos, dtype=float).copy()
    lo = allpos.min(axis=0)
    shape = np.zeros(2, dtype=np.int64)
    for ax in range(2):
        per = periodic[ax]
        if per is not None:
            a, b = per
            n = int(round((b - a) / dx))
            if n < 1 or abs(n * dx - (b - a)) > 1e-6 * (b - a):
                return False  # the period is not a whole number of cells
            # cell centres at a + (i + 1/2) dx, as the lattice lays them
            lo[ax] = a + 0.5 * dx
            allpos[:, ax] = a + np.mod(allpos[:, ax] - a, b - a)
            shape[ax] = n
    cells = np.rint((allpos - lo) / dx).astype(np.int64)
    if np.abs((allpos - lo) / dx - cells).max() > 0.25:
        return False
    for ax in range(2):
        if periodic[ax] is not None:
            cells[:, ax] %= shape[ax]
        else:
            shape[ax] = cells[:, ax].max() + 1
    nw = len(wall_pos)
    wall = np.zeros(shape, dtype=bool)
    wall[cells[:nw, 0], cells[:nw, 1]] = True
    fc = cells[nw:]
    occupied = np.zeros(shape, dtype=np.int64)
    np.add.at(occupied, (fc[:, 0], fc[:, 1]), 1)
    if occupied.max() > 1 or np.any(wall & (occupied > 0)):
        return False
    labels, count = ndimage.label(~wall)
    # join the labels that meet across a periodic seam (union-find on label ids)
    parent = np.arange(count + 1)

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for ax in range(2):
        if periodic[ax] is None:
            continue
        first = np.take(labels, 0, axis=ax)
        last = np.take(labels, shape[ax] - 1, axis=ax)
        for a, b in zip(first.tolist(), last.tolist(), strict=True):
            if a and b:
                ra, rb = root(a), root(b)
                if ra != rb:
                    parent[rb] = ra
    roots = np.array([root(k) for k in range(count + 1)])
    room_roots = np.unique(roots[labels[fc[:, 0], fc[:, 1]]])
    room = np.isin(roots[labels], room_roots) & ~wall
    for ax in range(2):
        reaches_face = (np.take(room, 0, axis=ax).any()
                        or np.take(room, shape[ax] - 1, axis=ax).any())
        if periodic[ax] is None and reaches_face:
            return False  # the room reaches the box's face: no wall closes it
    return bool(np.all(occupied[room] == 1))

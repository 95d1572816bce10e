"""Cell-linked-list neighbour search (numba), giving a CSR pair list reused by every term.

The list is built with a cut-off ``support + skin`` and rebuilt only when some particle has
moved more than half the skin since the last build (a Verlet list), so pair loops check
``r < support`` themselves. At each rebuild the particles are sorted into cell order, in
place, so neighbours sit close in memory. Periodic axes use the minimum-image convention:
pair loops get the period lengths ``(px, py)`` (0 for a non-periodic axis).
"""

from __future__ import annotations

import math
import time

import numpy as np

from sphkit.api.errors import ConfigError
from sphkit.api.particles import ParticleSet
from sphkit.sph.jit import jit, prange


@jit
def min_image(d: float, period: float) -> float:
    """Shortest signed separation along a periodic axis of length ``period`` (0: none)."""
    if period > 0.0:
        if d > 0.5 * period:
            return d - period
        if d < -0.5 * period:
            return d + period
    return d


#: cells are 1 / REACH of the cut-off wide, and a particle's candidates come from the
#: (2 REACH + 1)^2 cells around its own: with 2, an area of 6.25 rc^2 instead of 9 rc^2 for
#: 3 x 3 cells of rc. The pair pass of the 12k dam break: 1.43-1.48 ms with 1, 1.12-1.16 ms
#: with 2, 1.08-1.13 ms with 3 (2 threads, best of 30)
REACH = 2


@jit(parallel=True)
def _pairs(pos, order, cell_start, cx, cy, ncx, ncy, px, py, rc2, offsets, room, scratch,
           out, counts, reach):
    """Count the neighbours of every particle within sqrt(rc2) into ``counts[i]`` and list
    the first ``room`` of them into ``out[offsets[i]:]`` (room 0: count only). With
    ``scratch`` each particle owns room + 1 slots and every candidate is written, to slot
    min(count, room), whether it is accepted or not: no branch on the distance test, which
    rejects about two candidates in three and was mispredicted for many of them. ``order``
    lists the rows sorted by cell, ``cell_start`` where each cell's run starts in it. Cells
    are at least rc / ``reach`` wide, so candidates come from the cells within ``reach``
    of a particle's own, along each axis. Cells are numbered nx * ncy + ny, so the cells
    ny - reach .. ny + reach of a column are one contiguous run of ``order`` (unless y is
    periodic and the run wraps): one loop per column instead of one per cell."""
    n = pos.shape[0]
    for i in prange(n):
        c = 0
        base = offsets[i]
        xi = pos[i, 0]
        yi = pos[i, 1]
        y_lo = cy[i] - reach
        y_hi = cy[i] + reach
        contiguous = True
        if py > 0.0:
            contiguous = y_lo >= 0 and y_hi < ncy
        else:
            y_lo = max(y_lo, 0)
            y_hi = min(y_hi, ncy - 1)
        for ox in range(-reach, reach + 1):
            nx = cx[i] + ox
            if px > 0.0:
                nx = nx % ncx
            elif nx < 0 or nx >= ncx:
                continue
            col = nx * ncy
            for run in range(1 if contiguous else 2 * reach + 1):
                if contiguous:
                    j0 = cell_start[col + y_lo]
                    j1 = cell_start[col + y_hi + 1]
                else:
                    cell = col + (cy[i] + run - reach) % ncy
                    j0 = cell_start[cell]
                    j1 = cell_start[cell + 1]
                for q in range(j0, j1):
                    j = order[q]
                    dx = xi - pos[j, 0]
                    dy = yi - pos[j, 1]
                    if px > 0.0:
                        dx = min_image(dx, px)
                    if py > 0.0:
                        dy = min_image(dy, py)
                    accept = (dx * dx + dy * dy < rc2) & (j != i)
                    if scratch:
                        out[base + min(c, room)] = j
                        c += accept
                    elif accept:
                        if c < room:
                            out[base + c] = j
                        c += 1
        counts[i] = c


@jit(parallel=True)
def _compact(buf, stride, counts, start, index):
    """index[start[i]:start[i + 1]] = buf[i * stride:][:counts[i]]."""
    for i in prange(counts.shape[0]):
        b = i * stride
        s = start[i]
        for c in range(counts[i]):
            index[s + c] = buf[b + c]


@jit
def _cell_sort(pos, lo0, lo1, size0, size1, ncx, ncy):
    """Cell coordinates of every particle (clipped to the grid), the rows in cell order
    (a stable counting sort; cells numbered cx * ncy + cy) and where each cell's run starts
    in that order (ncx * ncy + 1 entries)."""
    n = pos.shape[0]
    ncell = ncx * ncy
    cx = np.empty(n, dtype=np.int64)
    cy = np.empty(n, dtype=np.int64)
    cell = np.empty(n, dtype=np.int64)
    cell_start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        a = min(max(int(math.floor((pos[i, 0] - lo0) / size0)), 0), ncx - 1)
        b = min(max(int(math.floor((pos[i, 1] - lo1) / size1)), 0), ncy - 1)
        cx[i] = a
        cy[i] = b
        cell[i] = a * ncy + b
        cell_start[cell[i] + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return cx, cy, order, cell_start


@jit
def _max_displacement(pos, ref, px, py):
    """Largest distance (m) of a particle from where it was at the last build. Serial: a
    parallel region cost more to start than this loop takes (0.5 ms against ~20 us at 12k
    particles)."""
    most = 0.0
    for i in range(pos.shape[0]):
        dx = min_image(pos[i, 0] - ref[i, 0], px)
        dy = min_image(pos[i, 1] - ref[i, 1], py)
        most = max(most, dx * dx + dy * dy)
    return math.sqrt(most)


class NeighborList:
    """Pairs within ``cutoff + skin`` (m) as CSR arrays ``start`` (n+1) and ``index``.

    ``periodic`` is, per axis, the periodic interval (lo, hi) or None.
    """

    def __init__(self, cutoff: float, skin: float,
                 periodic: tuple[tuple[float, float] | None, tuple[float, float] | None]
                 = (None, None), reorder_every: int = 10) -> None:
        """``reorder_every``: sort the particles themselves into cell order at every this
        many builds (1: at every build); the builds between find neighbours through a
        sorted index instead, since particles drift only a fraction of a cell per build
        and the memory order stays close to the cell order."""
        if cutoff <= 0 or skin < 0:
            raise ConfigError(f"neighbour search: cutoff {cutoff} must be > 0 and skin {skin} "
                              ">= 0 (m)")
        if reorder_every < 1:
            raise ConfigError(f"neighbour search: reorder_every = {reorder_every}; allowed: "
                              "an integer >= 1")
        self.reorder_every = reorder_every
        self.cutoff = cutoff
        self.skin = skin
        self.periodic = periodic
        self.period = np.array([0.0 if p is None else p[1] - p[0] for p in periodic])
        rc = cutoff + skin
        for axis, p in enumerate(periodic):
            if p is not None and (p[1] - p[0]) < 3 * rc:
                raise ConfigError(
                    f"periodic axis {'xy'[axis]} is {p[1] - p[0]:g} m long, shorter than three "
                    f"neighbour cut-offs ({3 * rc:g} m); enlarge the domain or reduce h")
        self.start = np.zeros(1, dtype=np.int64)
        self.index = np.zeros(0, dtype=np.int64)
        self.builds = 0
        #: wall seconds spent in :meth:`build` (the rebuilds), s
        self.build_seconds = 0.0
        self._ref: np.ndarray | None = None
        # one-pass builds: a buffer of ``_stride`` slots per particle, sized from the last
        # build's largest neighbour count; a particle with more falls back to two passes
        self._stride = 0
        self._buf = np.zeros(0, dtype=np.int64)

    @property
    def px(self) -> float:
        return float(self.period[0])

    @property
    def py(self) -> float:
        return float(self.period[1])

    def wrap(self, pos: np.ndarray) -> None:
        """Move positions back into the periodic interval of each periodic axis (in place)."""
        for axis, p in enumerate(self.periodic):
            if p is not None:
                lo, length = p[0], p[1] - p[0]
                pos[:, axis] = lo + np.mod(pos[:, axis] - lo, length)

    def update(self, ps: ParticleSet, force: bool = False) -> bool:
        """Rebuild (reordering ``ps``) if needed; True when a rebuild happened."""
        pos = ps.pos
        if (not force and self._ref is not None and len(self._ref) == len(pos)
                and _max_displacement(pos, self._ref, self.px, self.py) < 0.5 * self.skin):
            return False
        self.build(ps)
        return True

    def build(self, ps: ParticleSet) -> None:
        """Build the pair list; at every ``reorder_every``-th build (the first included) the
        particles are first sorted into cell order, in place."""
        t0 = time.perf_counter()
        pos = ps.pos
        self.wrap(pos)
        reorder = (self.builds % self.reorder_every == 0 or self._ref is None
                   or len(self._ref) != len(pos))
        self._list_pairs(pos, ps if reorder else None)
        self.builds += 1
        self.build_seconds += time.perf_counter() - t0

    def _list_pairs(self, pos: np.ndarray, reorder: ParticleSet | None) -> None:
        """The pair list of the positions ``pos`` (m; ``_ref`` becomes a copy); with
        ``reorder``, that particle set is first sorted into cell order (``pos`` is its
        ``pos``). Without, the list depends on ``pos`` and the buffer stride alone, so
        :meth:`restore` rebuilds from the positions of the last build the very list that
        build made."""
        rc = self.cutoff + self.skin
        lo = np.empty(2)
        ncell = np.empty(2, dtype=np.int64)
        size = np.empty(2)
        width = rc / REACH
        for axis, p in enumerate(self.periodic):
            if p is not None:
                lo[axis] = p[0]
                # at least 2 REACH + 1 cells (the axis is >= 3 cut-offs): the stencil of a
                # particle never wraps onto itself
                ncell[axis] = max(1, int((p[1] - p[0]) // width))
                size[axis] = (p[1] - p[0]) / ncell[axis]
            else:
                lo[axis] = pos[:, axis].min() if len(pos) else 0.0
                span = (pos[:, axis].max() - lo[axis]) if len(pos) else 0.0
                ncell[axis] = max(1, int(span // width) + 1)
                size[axis] = width
        n = len(pos)
        cx, cy, order, cell_start = _cell_sort(pos, lo[0], lo[1], size[0], size[1],
                                               int(ncell[0]), int(ncell[1]))
        if reorder is not None:
            reorder.reorder(order)
            cx = cx[order]
            cy = cy[order]
            order = np.arange(n, dtype=np.int64)
        counts = np.zeros(n, dtype=np.int64)
        args = (pos, order, cell_start, cx, cy, ncell[0], ncell[1], self.px, self.py, rc * rc)
        stride = self._stride
        start = np.zeros(n + 1, dtype=np.int64)
        if stride and len(self._buf) >= n * stride:
            # one pass: stride - 1 slots per particle and one scratch slot
            _pairs(*args, np.arange(n, dtype=np.int64) * stride, stride - 1, True, self._buf,
                   counts, REACH)
            np.cumsum(counts, out=start[1:])
            index = np.empty(start[-1], dtype=np.int64)
            if n and counts.max() <= stride - 1:
                _compact(self._buf, stride, counts, start, index)
            else:
                _pairs(*args, start, n, False, index, counts, REACH)
        else:
            _pairs(*args, start, 0, False, self._buf, counts, REACH)
            np.cumsum(counts, out=start[1:])
            index = np.empty(start[-1], dtype=np.int64)
            _pairs(*args, start, n, False, index, counts, REACH)
        most = int(counts.max()) if n else 0
        if most > stride - 1 or most < 0.7 * stride:
            self._stride = int(1.2 * most) + 5
            self._buf = np.empty(n * self._stride, dtype=np.int64)
        elif len(self._buf) < n * stride:
            self._buf = np.empty(int(1.1 * n) * stride, dtype=np.int64)
        self.start, self.index = start, index
        self._ref = pos.copy()

    def restart_state(self) -> dict[str, np.ndarray | int]:
        """What :meth:`restore` needs to rebuild this list exactly: the positions of the
        last build (m, in the particle set's row order), the build count and the stride."""
        ref = self._ref if self._ref is not None else np.zeros((0, 2))
        return {"ref": ref.copy(), "builds": self.builds, "stride": self._stride}

    def restore(self, state: dict) -> None:
        """Rebuild the list of a saved :meth:`restart_state` (the particle set must already
        be in the row order it had then): pair for pair the list that build made."""
        ref = np.ascontiguousarray(state["ref"], dtype=np.float64)
        if len(ref):
            self._list_pairs(ref.copy(), None)
        else:
            self._ref = None
        self._stride = int(state["stride"])
        self._buf = np.empty(len(ref) * self._stride, dtype=np.int64)
        self.builds = int(state["builds"])

    @property
    def pair_count(self) -> int:
        return int(self.start[-1])
